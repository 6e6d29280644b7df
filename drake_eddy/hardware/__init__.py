"""The rig side: the coil driver process and its amplifier backends."""
