"""Water drag on the floating raft (pure numpy).

The raft moves on the water surface (x, y, yaw). The drag is linear plus quadratic in the in-plane
velocity and in the yaw rate; the coefficients are those of scenario.DragConfig (N s/m, N s^2/m^2,
N m s, N m s^2), assumed for the default rig and identified on a real one (``drake-eddy identify-drag``).
"""

import math

import numpy as np


def drag_wrench(V_WB, linear, quadratic, angular_linear, angular_quadratic):
    """Drag [tau; f] (6) in the world frame for the spatial velocity ``V_WB`` = [w; v] (6) of the raft.

    Only the motion on the water counts: f = -(linear + quadratic |v_xy|) v_xy in the x-y plane [N],
    tau_z = -(angular_linear + angular_quadratic |w_z|) w_z [N m]; the other components are zero.
    """
    w_z, v_x, v_y = float(V_WB[2]), float(V_WB[3]), float(V_WB[4])  # Python floats: cheaper than 2-vectors
    scale = -(linear + quadratic * math.hypot(v_x, v_y))
    wrench = np.zeros(6)
    wrench[2] = -(angular_linear + angular_quadratic * abs(w_z)) * w_z
    wrench[3], wrench[4] = scale * v_x, scale * v_y
    return wrench
