"""Where the MuJoCo model folder comes from, and compiling it.

The model of the default parameters ships with the package: ``models/butterfly_robot/`` in the
source tree (a checkout or an editable install), or the same folder installed as package data of
``butterfly_mj.models`` (a wheel). Any other parameters or model variant is generated once
(:func:`butterfly_mj.mujoco.mjcf.write_model`, which needs trimesh) into the set-up cache under a
key of everything it depends on; a ``manifest.json`` of file hashes is checked at every load, and
a folder that fails the check is written again. With the cache disabled the folder is generated
into a temporary directory for each load.

>>> from butterfly_mj.model.params import RobotParams
>>> model = load_model(RobotParams())       # the shipped folder: no generation
>>> model.nu
1
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.resources
import json
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import mujoco

from butterfly_mj import cache
from butterfly_mj.errors import UserInputError
from butterfly_mj.model.params import RobotParams

__all__ = [
    "MujocoModelError",
    "ModelVariant",
    "packaged_model_dir",
    "model_folder",
    "load_model",
    "apply_dissipation",
]

MANIFEST = "manifest.json"
SOURCE_MODEL_DIR = Path(__file__).resolve().parents[2] / "models" / "butterfly_robot"


class MujocoModelError(UserInputError):
    """MuJoCo rejected a generated model; the message carries MuJoCo's text and the parameters."""


ModelVariant = dict[str, Any]


def packaged_model_dir() -> Path:
    """The model folder of the default parameters shipped with the package."""
    if (SOURCE_MODEL_DIR / "scene.xml").exists():
        return SOURCE_MODEL_DIR
    return Path(str(importlib.resources.files("butterfly_mj.models") / "butterfly_robot"))


def _hashes(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != MANIFEST
    }


def _is_intact(folder: Path) -> bool:
    try:
        manifest = json.loads((folder / MANIFEST).read_text())
    except (OSError, ValueError):
        return False
    return manifest == _hashes(folder)


@contextlib.contextmanager
def model_folder(params: RobotParams, **variant: Any) -> Iterator[Path]:
    """Yield a folder holding the scene of ``params`` and the variant options of
    :func:`~butterfly_mj.mujoco.mjcf.robot_xml` (shipped, cached or freshly generated)."""
    variant = _canonical(variant)
    if not variant and params == RobotParams():
        yield packaged_model_dir()
        return
    from butterfly_mj.mujoco import mjcf  # imports trimesh: only when a folder must be written

    kinds = cache.entry_dir("models")
    if kinds is None:
        with tempfile.TemporaryDirectory(prefix="butterfly_mj_model_") as tmp:
            yield mjcf.write_model(params, Path(tmp) / "butterfly_robot", **variant)
        return
    folder = kinds / cache.key("model", {"params": params.to_dict(), **variant})
    if not _is_intact(folder):
        mjcf.write_model(params, folder, force=True, **variant)
        (folder / MANIFEST).write_text(json.dumps(_hashes(folder), indent=1))
    yield folder


def compile_scene(path: Path, params: RobotParams | None = None) -> mujoco.MjModel:
    """Compile a scene file, turning MuJoCo's rejection into :class:`MujocoModelError`."""
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        where = f"generated from parameters {params.to_dict()}" if params else f"in {path}"
        raise MujocoModelError(f"MuJoCo rejected the model {where}: {exc}") from None


def load_model(
    params: RobotParams,
    *,
    model_dir: str | Path | None = None,
    timestep: float | None = None,
    **variant: Any,
) -> mujoco.MjModel:
    """Compile the scene of ``params`` (see the module docstring); ``model_dir`` compiles a
    given folder instead. ``variant``: ``torque_limit``, ``plates_locked``, ``collision``,
    ``polygon_pieces`` (options of :func:`~butterfly_mj.mujoco.mjcf.robot_xml`) and ``contact``
    (:class:`~butterfly_mj.mujoco.settings.ContactSettings`). ``timestep`` [s] is short for
    ``contact=ContactSettings.for_timestep(timestep)``. The contact settings are written into
    the compiled model: a time step needs no model folder of its own."""
    from butterfly_mj.mujoco.settings import ContactSettings

    if params.effective_radius_is_overridden:
        # The model's ball rolls where its geometry puts it; a state map built on another
        # radius would run two geometries at once (a meaningless episode, not an error).
        true = (params.R_b**2 - (params.d / 2) ** 2) ** 0.5
        raise UserInputError(
            f"--param effective_radius={params.effective_radius:g}: the MuJoCo model's ball rolls"
            f" at sqrt(R_b^2 - (d/2)^2) = {true:g} m from its geometry; set R_b and d instead"
            " (the override is for the analytic models only)"
        )
    contact = variant.pop("contact", None)
    if timestep is not None:
        if contact is not None:
            raise TypeError("load_model: give timestep or contact, not both")
        contact = ContactSettings.for_timestep(timestep)
    if model_dir is not None:
        model = compile_scene(Path(model_dir) / "scene.xml", params)
    else:
        # The folder holds the conservative robot; the dissipation is set on the compiled model.
        with model_folder(params.conservative(), **variant) as folder:
            model = compile_scene(folder / "scene.xml", params)
    if contact is not None:
        contact.apply(model)
    return apply_dissipation(model, params)


def apply_dissipation(model: mujoco.MjModel, params: RobotParams) -> mujoco.MjModel:
    """Set the ball's spin damping of ``params`` on a compiled ``model`` (in place; returned):
    the damping of the ball's three rotational degrees of freedom, which MuJoCo integrates
    implicitly. (The rolling resistance is a torque the runtime applies before each step,
    :class:`~butterfly_mj.mujoco.runtime.ButterflyMujoco`.) With zero the model is left as
    compiled."""
    if params.ball_damping > 0:
        ball = model.joint("ball")
        start = int(ball.dofadr[0]) + 3
        model.dof_damping[start : start + 3] = params.ball_damping
    return model


def _canonical(variant: dict[str, Any]) -> dict[str, Any]:
    """The variant options that differ from the defaults (unknown names are refused)."""
    from butterfly_mj.mujoco.settings import VARIANT_DEFAULTS

    unknown = set(variant) - set(VARIANT_DEFAULTS)
    if unknown:
        raise TypeError(f"load_model: unknown model options {sorted(unknown)}")
    return {k: v for k, v in variant.items() if v != VARIANT_DEFAULTS[k]}
