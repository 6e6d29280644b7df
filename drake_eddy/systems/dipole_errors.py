"""DipoleErrors: the dipoles the coils really make, from the ones the coil stage reports."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_eddy.signals import AXIS, COMMAND_SIZE, STRENGTH, coil_rows


class DipoleErrors(LeafSystem):
    """The true rotating dipoles of coils whose gains and axes differ from the calibration the coil
    stage uses (realism.truth_errors): coil k's true dipole is ``gain_factors[k]`` times the reported
    strength about ``axis_rotations[k]`` (3x3, world) times the reported axis, at the same frequency.
    (A scalar gain error and a rotated coil frame keep the rotating dipole circular: m_true = g R_err
    R_WC A i for the currents i the driver sets from its believed A.)

    Input port ``dipoles`` (5N): the coil stage's realised dipoles (signals.CoilRow per coil), which the
    station reports; output port ``dipoles`` (5N): the true ones, for the eddy-current wrench. Direct
    feedthrough, no state (the coil stage's zero-order hold is in front of it). An off coil (M = 0)
    stays off.
    """

    def __init__(self, gain_factors, axis_rotations):
        super().__init__()
        self._gains = np.asarray(gain_factors, dtype=float).reshape(-1)
        n = len(self._gains)
        self._rotations = np.asarray(axis_rotations, dtype=float).reshape(n, 3, 3)
        if n == 0 or not (np.all(np.isfinite(self._gains)) and np.all(self._gains > 0)):
            raise ValueError(f"gain_factors must be finite and > 0, one per coil, got {gain_factors!r}")
        for k, R in enumerate(self._rotations):
            if not (np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.linalg.det(R) > 0):
                raise ValueError(f"axis_rotations[{k}] must be a rotation matrix, got {R!r}")
        self.DeclareVectorInputPort("dipoles", COMMAND_SIZE * n)
        self.DeclareVectorOutputPort("dipoles", COMMAND_SIZE * n, self._calc)

    def _calc(self, context, output):
        rows = coil_rows(self.get_input_port().Eval(context), len(self._gains)).copy()
        rows[:, STRENGTH] *= self._gains
        rows[:, AXIS] = np.einsum("kij,kj->ki", self._rotations, rows[:, AXIS])
        output.SetFromVector(rows.reshape(-1))
