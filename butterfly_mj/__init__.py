"""butterfly-mj: the Butterfly Robot modelled, planned, stabilised and simulated, and validated in
MuJoCo.

Subpackages, from the ground up (each imports only those above it in this list):

* :mod:`butterfly_mj.model` - parameters, the rim, geometry, the analytic models and simulators;
* :mod:`butterfly_mj.planning` - virtual holonomic constraints, orbits, feasibility, design;
* :mod:`butterfly_mj.mujoco` - the MJCF model, the contact core, episodes and sweeps, camera;
* :mod:`butterfly_mj.sensing` - the delay-aware ball estimator, the camera model;
* :mod:`butterfly_mj.studies` - verification, validation, cross-validation, regions of attraction;
* :mod:`butterfly_mj.cli` - the ``butterfly-mj`` command (the only importer of :mod:`controllers`).

The public API, one call each with the command line's defaults (:mod:`butterfly_mj.api`):
:func:`robot`, :func:`plan`, :func:`episode`, :func:`contact_forces`, :func:`mujoco_model`,
:class:`CameraModel` (for ``episode(..., sensor="camera-model", camera=...)``);
gains from :func:`controllers.stabilize`. They are loaded on first use, so that importing a
submodule does not import them all.
"""

import os as _os
import sys as _sys

# Headless rendering: MuJoCo picks its GL backend when it is first imported, so choose EGL (Mesa
# renders on the CPU) before any submodule imports mujoco, unless the user chose or has a display.
# Imported by mujoco's own plugin loading (mujoco is then in sys.modules) it leaves the choice be.
if (
    "MUJOCO_GL" not in _os.environ
    and not _os.environ.get("DISPLAY")
    and "mujoco" not in _sys.modules
):
    _os.environ["MUJOCO_GL"] = "egl"

# The rim contact in MuJoCo's narrow phase (butterfly_mj.mujoco.rim_contact): installed on import,
# so that every MuJoCo tool in this process rolls the ball on the packaged model.
from butterfly_mj.mujoco import rim_contact as _rim_contact  # noqa: E402

_rim_contact.install()

__version__ = "0.2.0"

__all__ = [
    "robot", "plan", "episode", "contact_forces", "mujoco_model", "CameraModel", "__version__",
]  # fmt: skip


def __dir__() -> list[str]:
    """The public API (its names load lazily, so they are listed here)."""
    return sorted({*globals(), *__all__})


def __getattr__(name: str):
    if name in __all__:
        from butterfly_mj import api

        return getattr(api, name)
    raise AttributeError(f"module 'butterfly_mj' has no attribute {name!r}")
