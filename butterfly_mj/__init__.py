"""butterfly-mj: the Butterfly Robot modelled, planned, stabilised and simulated.

Topic modules: :mod:`~butterfly_mj.model.params` (Table 2.1), :mod:`~butterfly_mj.model.rim` and
:mod:`~butterfly_mj.model.geometry` (the rim and the ball-centre curve), :mod:`~butterfly_mj.model.dynamics`
(the models in generalized and excessive coordinates), :mod:`~butterfly_mj.studies.verify` (the report's
Sec. 2.5 scenarios) and :mod:`~butterfly_mj.cli` (the ``butterfly-mj`` command).
"""

import os as _os

# Headless rendering: MuJoCo picks its GL backend when it is first imported, so choose EGL (Mesa
# renders on the CPU) before any submodule imports mujoco, unless the user chose or has a display.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"
