# The default rig (physics.md section 7; issue "Raft plant ..."): four Omnimagnets 0.15 m below the raft's
# plane at (+-0.10, +-0.10) m, m_max 40 A m^2, 10 Hz; the paper's copper sphere on a planar raft.
# Every named entry is a runnable scenario:  drake-eddy run --scenario_file diagrams/rig.yaml --scenario_name NAME
# Coil order (port order of coils.dipole_commands): (+x,+y), (-x,+y), (-x,-y), (+x,-y).

# The rig at rest: the coils off (open_loop with no rows), the raft coasting from rest.
Rig: &rig
  open_loop: {commands: []}
  rig:
    coils:
      - {position: [0.10, 0.10, -0.15], rpy_deg: [0, 0, 0], gain: 4.94, current_limit: 15.0}
      - {position: [-0.10, 0.10, -0.15], rpy_deg: [0, 0, 0], gain: 4.94, current_limit: 15.0}
      - {position: [-0.10, -0.10, -0.15], rpy_deg: [0, 0, 0], gain: 4.94, current_limit: 15.0}
      - {position: [0.10, -0.10, -0.15], rpy_deg: [0, 0, 0], gain: 4.94, current_limit: 15.0}
    m_max: 40.0
    freq_hz: 10.0
    max_freq_hz: 30.0
    coil_period: 0.05
  object: {shape: copper_sphere, model: truth}
  raft: {variant: planar, initial_xy: [0.0, 0.0], initial_yaw_deg: 0.0}
  drag: {linear: 0.02, quadratic: 0.5, angular_linear: 2.0e-5, angular_quadratic: 0.0}
  sensor: {kind: ideal, rate_hz: 30.0, position_noise_m: 2.0e-4, rotation_noise_rad: 2.0e-3}
  time_step: 0.05
  duration: 60.0
  seed: 0

# Open loop: coil 0 (+x,+y) spins its dipole about world y at full strength; the raft, starting above
# the tank centre, is pushed away from that coil and dragged along the rotation.
OpenLoopCopper: &open_loop
  <<: *rig
  open_loop:
    commands:
      - [40.0, 0.0, 1.0, 0.0, 10.0]

OpenLoopCopperFree:
  <<: *open_loop
  raft: {variant: free, initial_xy: [0.0, 0.0], initial_yaw_deg: 0.0}

OpenLoopCopperCamera:
  <<: *open_loop
  sensor: {kind: rendered}
  duration: 5.0

# The drag coast-down (issue 13; `drake-eddy identify-drag` on its run folder determines all four drag
# terms): the raft starts above coil 2 (-x,-y); coil 2 spins it up about the vertical for 20 s (40 A m^2
# at 30 Hz: about 1.5 rad/s), then pushes it along +x for 10 s (axis +y, 10 Hz: about 13 mm/s), then all
# coils are off and the raft coasts for 90 s, its speed and yaw rate decaying through both the linear
# and the quadratic regimes. Run it, then:  drake-eddy identify-drag out/DragCoastDown --out drag.yaml
DragCoastDown:
  <<: *rig
  raft: {variant: planar, initial_xy: [-0.10, -0.10], initial_yaw_deg: 0.0}
  open_loop:
    schedule:
      - {start: 0.0, commands: [[0, 0, 0, 0, 0], [0, 0, 0, 0, 0], [40.0, 0.0, 0.0, 1.0, 30.0]]}
      - {start: 20.0, commands: [[0, 0, 0, 0, 0], [0, 0, 0, 0, 0], [40.0, 0.0, 1.0, 0.0, 10.0]]}
      - {start: 30.0, commands: []}
  duration: 120.0
