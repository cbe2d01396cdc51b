"""Solver and contact settings of the generated MuJoCo model, and the model variants.

Kept apart from :mod:`butterfly_mj.mujoco.mjcf` (which imports trimesh) so that the runtime can
read them without the mesh library. The values and why they were chosen are in the model README
(``models/butterfly_robot/README.md``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from butterfly_mj.errors import UserInputError

__all__ = ["ContactSettings", "VARIANT_DEFAULTS"]


@dataclasses.dataclass(frozen=True)
class ContactSettings:
    """Physics settings written into the MJCF.

    Attributes
    ----------
    timestep : float
        MuJoCo time step [s].
    solref : (float, float)
        Contact time constant [s] and damping ratio.
    solimp : (float, float, float)
        Impedance dmin, dmax and width [m].
    friction : float
        Sliding friction coefficient (torsional 0.005, rolling 0.0001).
    adaptive : bool
        Lower the contact impedance per step where the ball must accelerate away from the flat
        contact face (:func:`butterfly_mj.mujoco.contact.impedance`); else keep solimp's dmin.
    impedance_safety, impedance_floor : float
        The factor on the away-acceleration ratio, and the lowest impedance used.
    """

    timestep: float = 0.00025
    integrator: str = "Euler"
    solref: tuple[float, float] = (0.0005, 1.0)
    solimp: tuple[float, float, float] = (0.95, 0.99, 0.001)
    friction: float = 1.0
    adaptive: bool = True
    impedance_safety: float = 1.5
    impedance_floor: float = 0.03

    #: The contact's time constant in time steps: MuJoCo's stiffest stable choice (it clamps a
    #: smaller one to 2 dt). With a time constant fixed while dt shrinks, contact drops came
    #: back (1167 in 20 s on surov2015 at dt = 0.0625 ms with 0.5 ms); with 2 dt, none at any
    #: step from 1 ms to 0.0625 ms (model README, "Time step and convergence").
    TIME_CONSTANT_STEPS = 2.0

    @classmethod
    def for_timestep(cls, timestep: float, **overrides: Any) -> ContactSettings:
        """The package's contact settings at ``timestep`` [s]: solref's time constant
        :attr:`TIME_CONSTANT_STEPS` steps, everything else the defaults (or ``overrides``)."""
        if not (isinstance(timestep, (int, float)) and math.isfinite(timestep) and timestep > 0):
            raise UserInputError(f"timestep: must be positive seconds, got {timestep!r}")
        solref = (cls.TIME_CONSTANT_STEPS * float(timestep), 1.0)
        return cls(timestep=float(timestep), solref=solref, **overrides)

    def apply(self, model: Any) -> Any:
        """Write these settings into a compiled model of the robot (in place; returned): the
        time step, integrator, the ball-plate pairs' solref, solimp and sliding friction, and
        the adaptive impedance's numeric. The model's own file keeps the defaults."""
        import mujoco

        model.opt.timestep = self.timestep
        model.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{self.integrator.upper()}")
        if model.npair:
            model.pair_solref[:] = self.solref
            model.pair_solimp[:, :3] = self.solimp
            model.pair_friction[:, :2] = self.friction
        names = {model.numeric(i).name for i in range(model.nnumeric)}
        if "butterfly_impedance" in names:
            model.numeric("butterfly_impedance").data[:] = [
                float(self.adaptive),
                self.impedance_safety,
                self.impedance_floor,
            ]
        return model

    def __post_init__(self) -> None:
        object.__setattr__(self, "solref", tuple(float(v) for v in self.solref))
        object.__setattr__(self, "solimp", tuple(float(v) for v in self.solimp))
        if not (math.isfinite(self.timestep) and 0 < self.timestep <= 0.01):
            raise UserInputError(f"timestep: must lie in (0, 0.01] s, got {self.timestep!r}")
        if self.integrator not in ("implicitfast", "Euler", "RK4", "implicit"):
            raise UserInputError(f"integrator: a MuJoCo integrator name, got {self.integrator!r}")
        if len(self.solref) != 2 or not all(v > 0 for v in self.solref):
            raise UserInputError(f"solref: two positive numbers, got {self.solref!r}")
        lo, hi, width = (*self.solimp, 0.0, 0.0, 0.0)[:3]
        if len(self.solimp) != 3 or not (0 < lo <= hi < 1 and width > 0):
            raise UserInputError(f"solimp: need 0 < dmin <= dmax < 1, width > 0: {self.solimp!r}")
        if not (math.isfinite(self.friction) and self.friction > 0):
            raise UserInputError(f"friction: must be positive, got {self.friction!r}")
        if not (0 < self.impedance_floor <= self.solimp[0] and self.impedance_safety >= 0):
            raise UserInputError(
                "impedance_floor: must lie in (0, solimp dmin], impedance_safety >= 0; got"
                f" {self.impedance_floor!r}, {self.impedance_safety!r}"
            )

    def runtime_numeric(self) -> str:
        """The data of the model's ``butterfly_impedance`` numeric: what the runtime reads to
        adapt the impedance (adaptive flag, safety, floor)."""
        return f"{int(self.adaptive)} {self.impedance_safety:g} {self.impedance_floor:g}"

    def mjcf(self) -> dict[str, str]:
        """The attribute strings of a contact pair."""
        f = self.friction
        return {
            "solref": " ".join(f"{v:g}" for v in self.solref),
            "solimp": " ".join(f"{v:g}" for v in self.solimp),
            "friction": f"{f:g} {f:g} 0.005 0.0001 0.0001",
            "geom_friction": f"{f:g} 0.005 0.0001",
        }


#: Options of a model variant and their defaults (the shipped model).
VARIANT_DEFAULTS: dict[str, Any] = {
    "torque_limit": None,
    "plates_locked": False,
    "collision": "tangent",
    "polygon_pieces": 360,
    "contact": ContactSettings(),
}
