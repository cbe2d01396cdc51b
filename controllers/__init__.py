"""Feedback for the Butterfly Robot: transverse coordinates, Riccati solvers, Floquet analysis.

:func:`stabilize` is the one call: an orbit in, verified periodic gains and the runtime
controller out, with ``butterfly-mj stabilize``'s defaults (reference Riccati solver, Q = I,
gamma = 1, gains designed for a 1 kHz zero-order hold). ``butterfly-mj episode`` and the other
MuJoCo commands weight the transverse energy coordinate z ten times more
(:data:`EPISODE_Q`): the integration error of MuJoCo's step shifts the orbit's energy level a
little, and the heavier z weight halves the residual it leaves (60 s from rest, transverse norm
over the last period: designed 0.0022 with Q = I, 0.0016 with EPISODE_Q; surov2015 0.0086 and
0.0046). Both are stabilising.
"""

import numpy as np

from butterfly_mj.planning.presets import EPISODE_Q_DIAG
from controllers.synthesis import ControlSettings, Stabilization, StabilizationError, stabilize

#: The LQR state weight of the MuJoCo commands (``--Q 1,1,10``).
EPISODE_Q = np.diag(EPISODE_Q_DIAG)

__all__ = ["stabilize", "Stabilization", "StabilizationError", "ControlSettings", "EPISODE_Q"]
