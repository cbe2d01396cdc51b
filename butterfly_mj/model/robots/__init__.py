"""Robot presets shipped as TOML (loadable with ``--params`` as well as ``--robot``).

>>> robot_params("ntnu").R_b
0.0166
>>> robot_torque_max("ntnu")
0.1
>>> sorted(ROBOTS)
['ntnu', 'report']
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.params import RobotParams, load_params

__all__ = [
    "ROBOTS",
    "ROBOT_ORBITS",
    "DEFAULT_TORQUE_MAX",
    "robot_file",
    "robot_params",
    "robot_torque_max",
]

#: Preset name -> what it is.
ROBOTS = {
    "report": "Table 2.1 of the report (the default)",
    "ntnu": "the NTNU lab robot: 5-term rim, 27 mm plate gap",
}


#: Preset name -> (slow, fast) orbit presets of :mod:`butterfly_mj.planning.presets` that
#: validate-mujoco drives and closes the loop on: the report's robot cannot run the NTNU VHC,
#: and the NTNU robot cannot run Surov's speed (its separatrix is at 1.43 rad/s).
ROBOT_ORBITS = {"report": ("designed", "surov2015"), "ntnu": ("ntnu", "ntnu")}

#: The plate motor's torque bound [N m] of a robot whose file gives none (the NTNU course code's).
DEFAULT_TORQUE_MAX = 0.1


def robot_file(name: str) -> Path:
    """The TOML file of a robot preset."""
    if name not in ROBOTS:
        raise UserInputError(f"--robot: unknown robot {name!r} (known: {', '.join(ROBOTS)})")
    return Path(str(resources.files(__name__) / f"{name}.toml"))


def robot_params(name: str) -> RobotParams:
    """The parameters of a robot preset."""
    return load_params(robot_file(name))


def robot_torque_max(name: str) -> float:
    """The largest torque of a robot preset's plate motor [N m] (its file's ``[motor]`` table)."""
    with robot_file(name).open("rb") as fh:
        motor = tomllib.load(fh).get("motor", {})
    value = motor.get("torque_max", DEFAULT_TORQUE_MAX)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise UserInputError(f"{name}.toml: [motor].torque_max must be a positive number")
    return float(value)
