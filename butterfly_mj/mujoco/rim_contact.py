"""The rim contact inside MuJoCo's narrow phase, so that any MuJoCo tool steps the robot.

MuJoCo's narrow phase is a replaceable table of functions, ``mjCOLLISIONFUNC[type1][type2]``
(MuJoCo API reference, "Global variables"). :func:`install` puts the package's C function
(``butterfly_rim_collide`` in ``_native.c``) at ``[mjGEOM_SPHERE][mjGEOM_BOX]``. For a model
that describes its rim (the numeric ``butterfly_rim``: c0, n, the n cosine and n sine
coefficients of delta) and marks each plate's box geom as a rim edge (geom user value 1), the
function returns the exact contact of the ball with the smooth rim's edge corner: the rim point
closest to the ball centre by Newton's method, the normal from the ball to the corner, the
tangent along the rim, the distance and the midpoint. Every other sphere-box pair goes to
MuJoCo's own function, unchanged.

The table is global to the process. It is installed

* when :mod:`butterfly_mj` is imported, and
* when ``mujoco`` is imported in an environment where butterfly-mj is installed: the ``mujoco``
  package runs every ``mujoco.plugins`` entry point at the end of its ``__init__`` (MuJoCo 4.x;
  this hook is not documented by MuJoCo, so the package installs itself on import as well).

So ``mujoco.MjModel.from_xml_path("models/butterfly_robot/scene.xml")`` can be stepped with
``mujoco.mj_step(m, d, nstep)``, ``mujoco.rollout`` or the stock viewer, and the ball rolls.

Without the extension (no C compiler at install, or built against other MuJoCo headers) nothing
is installed: the package then re-poses the boxes tangent to the rim before every step itself
(the tangent-box path, :mod:`butterfly_mj.mujoco.contact`), says so once on stderr, and stock
tools see two static boxes. ``BUTTERFLY_MJ_RIM_CONTACT=0`` keeps MuJoCo's table untouched.

>>> import mujoco
>>> from butterfly_mj.mujoco.files import load_model
>>> from butterfly_mj.model.params import RobotParams
>>> engine_contact(load_model(RobotParams())) == installed()
True
"""

from __future__ import annotations

import ctypes
import sys

from butterfly_mj.mujoco import extension

__all__ = [
    "RIM_NUMERIC",
    "RIM_EDGE_MARK",
    "install",
    "uninstall",
    "installed",
    "marks_rim_edges",
    "engine_contact",
    "use_tangent_boxes",
    "entry_point",
]

RIM_NUMERIC = "butterfly_rim"
RIM_EDGE_MARK = 1.0
_state = {"installed": False, "told": False}


def _table(ext: extension.Extension) -> ctypes.c_void_p:
    """The address of MuJoCo's ``mjCOLLISIONFUNC`` table."""
    n = ext.lib.butterfly_geom_types()
    table = (ctypes.c_void_p * (n * n)).in_dll(ext.libmujoco, "mjCOLLISIONFUNC")
    return ctypes.c_void_p(ctypes.addressof(table))


def _why_not() -> str:
    """Empty when the function can be installed, else the reason."""
    if extension.switched_off("BUTTERFLY_MJ_RIM_CONTACT"):
        return "BUTTERFLY_MJ_RIM_CONTACT=0 is set"
    ext = extension.load()
    if not ext.usable:
        return ext.reason
    if not ext.lib.butterfly_rim_collision_built():
        return "the C extension was built against MuJoCo headers older than 4.2"
    return ""


def install(*, quiet: bool = False) -> bool:
    """Install the rim narrow phase into MuJoCo's table (idempotent); True when it is in.

    Where it cannot be installed the reason is printed once on stderr (unless ``quiet`` or the
    user switched it off), and the package runs on the tangent-box path."""
    if _state["installed"]:
        return True
    why = _why_not()
    if why:
        if not quiet and not _state["told"] and "BUTTERFLY_MJ_RIM_CONTACT" not in why:
            print(
                f"butterfly-mj: the rim contact is not in MuJoCo's narrow phase ({why}); episodes"
                " run on the tangent-box path, and stock MuJoCo tools cannot roll the ball",
                file=sys.stderr,
            )
        _state["told"] = True
        return False
    ext = extension.load()
    ext.lib.butterfly_install_rim_collision(_table(ext))
    _state["installed"] = True
    return True


def uninstall() -> None:
    """Give MuJoCo its own sphere-box function back (for tests; :func:`install` re-installs)."""
    if _state["installed"]:
        ext = extension.load()
        ext.lib.butterfly_uninstall_rim_collision(_table(ext))
        _state["installed"] = False


def installed() -> bool:
    """True while the rim narrow phase is in MuJoCo's table."""
    return _state["installed"]


def marks_rim_edges(model) -> bool:
    """True when the compiled ``model`` describes its rim and marks rim-edge geoms."""
    names = {model.numeric(i).name for i in range(model.nnumeric)}
    if RIM_NUMERIC not in names or model.nuser_geom < 1:
        return False
    return bool((model.geom_user[:, 0] == RIM_EDGE_MARK).any())


def engine_contact(model) -> bool:
    """True when MuJoCo itself computes ``model``'s rim contact (no box posing needed)."""
    return installed() and marks_rim_edges(model)


def use_tangent_boxes(model):
    """Unmark ``model``'s rim edges (in place; returned): MuJoCo's own sphere-box function then
    collides the boxes and the package poses them tangent to the rim before every step. The
    fallback path, kept for agreement tests against the engine contact."""
    if model.nuser_geom >= 1:
        column = model.geom_user[:, 0]
        column[column == RIM_EDGE_MARK] = 0.0
    return model


def entry_point() -> None:
    """The ``mujoco.plugins`` entry point: install quietly (``import mujoco`` must not print)."""
    install(quiet=True)
