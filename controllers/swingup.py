"""Swing-up from rest to the planned orbit: pump the orbit's integral of motion, then switch to
the transverse LQR.

From rest (q = 0, the ball in the top waist's dip; every equilibrium is unstable, the motor
holds this one) the ball must be brought up to the orbit's speed. On the VHC the zero dynamics
keep the integral of motion I = phi'^2 - phi'*(phi)^2 (:meth:`~butterfly_mj.planning.orbit.
PeriodicOrbit.integral_of_motion`; I = 0 on the orbit, I = -phi'*(0)^2 at rest), and the
input reaches it through the ball's equation: along the transverse dynamics
z' = ... + b3 v with b3 = -(m x1 - J_b/R) / alpha, which keeps one sign along the orbit
(checked), so dI/dt = 2 phi' z' has the sign of b3 phi' v. The pumping law, through the same
partial feedback linearisation y'' = v as the LQR,

    v = -k_p y - k_d y' + k_e (0 - I) sgn(b3 phi')      (sgn(0) = +1: the first push)

holds the VHC (PD on y) and drives I toward the orbit's level. The switch to the transverse LQR
(the stated rule): the first control period in which ``|x_perp| <= capture_norm`` with phi' > 0
(0.1 by default, well inside the LQR's measured region of attraction: its episodes from rest,
``|x_perp|`` = 0.5, are attracted); it is latched, so the law never switches back. The latch is the
law's memory, one per simulation (:class:`~controllers.memory.PeriodMemory`).

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> from butterfly_mj.planning.presets import orbit_from_preset
>>> from controllers import EPISODE_Q, stabilize
>>> lqr = stabilize(orbit_from_preset(RobotParams(), "designed"), Q=EPISODE_Q).controller
>>> law = swing_up(lqr).fresh()
>>> bool(law(np.zeros(4)) > 0)          # from rest: the first push
True
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.fields import check, setting
from controllers.lqr import TransverseLQR
from controllers.memory import PeriodMemory
from controllers.transverse import TransverseModel

__all__ = ["SwingUp", "swing_up"]

Array = NDArray[np.float64]


@dataclasses.dataclass
class SwingUp(PeriodMemory, TransverseLQR):
    """The swing-up law (module docstring) on the transverse LQR's tables.

    Parameters
    ----------
    orbit, phi_gain, gains, torque_limit, source, hold_period
        As :class:`~controllers.lqr.TransverseLQR` (the gains the law is built on).
    k_p, k_d : float
        The PD on y that holds the VHC [1/s^2, 1/s].
    k_e : float
        The pumping gain [1/rad] (v per unit of I's error).
    capture_norm : float
        The switch's bound on ``|x_perp|``.
    """

    k_p: float = setting(100.0, "PD on y: k_p [1/s^2]", lo=0, open_lo=True, flag="k_p")
    k_d: float = setting(20.0, "PD on y: k_d [1/s]", lo=0, open_lo=True, flag="k_d")
    k_e: float = setting(50.0, "pumping gain", lo=0, open_lo=True, flag="k_e")
    capture_norm: float = setting(0.1, "switch bound", lo=0, open_lo=True, flag="capture_norm")

    def __post_init__(self) -> None:
        check(self)
        super().__post_init__()
        phi = self.orbit.phi0 + np.linspace(0.0, 2 * np.pi, 2048, endpoint=False)
        b3 = TransverseModel(self.orbit).linearization(phi)[1][:, 2]
        if b3.min() * b3.max() <= 0:
            raise UserInputError("swing-up: b3 changes sign along the orbit (no pumping sign)")
        self._sign = 1.0 if b3[0] > 0 else -1.0
        self._reset_memory()

    _reaches = True

    def _reaching(self, row: Any, y: Any, dy: Any, z: Any, xp) -> Any:
        """In pumping mode (self._now == 0) the pumping law instead of the LQR's v."""
        v_star, k_y, k_dy, k_z = row[3], row[4], row[5], row[6]
        dphi = z + v_star
        integral = z * (z + 2.0 * v_star)  # phi'^2 - phi'*^2
        push = xp.where(self._sign * dphi >= 0.0, 1.0, -1.0)
        pump = -self.k_p * y - self.k_d * dy - self.k_e * integral * push
        return (1.0 - self._now) * (pump - (k_y * y + k_dy * dy + k_z * z))

    def _before(self, memory: Array, states: Array) -> Array:
        """Latched: captured once ``|x_perp| <= capture_norm`` with phi' > 0."""
        return np.maximum(memory, self.captures(states).astype(float))

    def captures(self, states: ArrayLike) -> NDArray[np.bool_]:
        """The switch rule at states (n, 4): ``|x_perp| <= capture_norm`` and phi' > 0."""
        x = np.atleast_2d(np.asarray(states, dtype=float))
        near = np.linalg.norm(self.transverse(x), axis=-1) <= self.capture_norm
        return near & (x[:, 3] > 0.0)

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "type": "SwingUp", "k_p": self.k_p, "k_d": self.k_d,
                "k_e": self.k_e, "capture_norm": self.capture_norm,
                "switch": "latched: first |x_perp| <= capture_norm with phi' > 0"}  # fmt: skip


def swing_up(law: TransverseLQR, **gains: float) -> SwingUp:
    """The swing-up law on the transverse LQR ``law`` (``gains``: of :class:`SwingUp`).

    Raises
    ------
    UserInputError
        If ``law`` is another orbital law (the swing-up switches to the transverse LQR).
    """
    if type(law) is not TransverseLQR:
        raise UserInputError(
            "--task swingup: it switches to the transverse LQR (--controller lqr), got"
            f" {type(law).__name__}"
        )
    source = {**law.source, "controller": "swingup"}
    return SwingUp(law.orbit, law.phi_gain, law.gains, law.torque_limit, source,
                   law.hold_period, **gains)  # fmt: skip
