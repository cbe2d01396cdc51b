"""Equilibria of the ball and plates at rest, their linearisation and their stability.

At rest (theta' = phi' = 0) the generalized model reduces to ``G(q) = [u, 0]``:

* the ball's equation ``G2 = m g s' (Pi(theta) tau) . e_y = 0``: the rim's tangent at the ball
  is horizontal in the world, so for each ball angle phi the plates' angle is
  ``theta = atan2(-tau_y, tau_x)`` (the other root, theta + pi, puts the ball under the rim:
  F_n = -m g, refused);
* the plates' equation: the motor holds the ball's moment about the hinge, ``u = G1 = m g x_ball``
  (the plates are balanced about the hinge).

So the equilibria form one family along the rim, one per phi, each with F_n = m g. With the torque
held at ``u``, every one of them is unstable on both robots the package ships (a saddle in each
pair of modes but one: the top waist has a centre for the ball in its dip and a saddle for the
plates, which tip like an inverted pendulum because the dip's centre of curvature lies above the
hinge); :func:`equilibrium` computes the eigenvalues rather than assume it.

Linearisation at an equilibrium (analytic): with ``B_u = [1, 0]`` and ``M`` the mass matrix,

    q'' = M^-1 (B_u u - C(q, q') q' - G(q) + Q_diss)

and at rest ``B_u u - G = 0`` and ``C q'`` is quadratic in q', so

    d q'' / d q  = -M^-1 dG/dq,   d q'' / d q' = M^-1 dQ_diss/dq',   d q'' / du = M^-1 B_u

with the Hessian of the potential (d tau / d phi = -s' curvature n_out)

    dG1/dtheta = -m g (Pi rho)_y,  dG1/dphi = dG2/dtheta = m g s' (Pi tau)_x,
    dG2/dphi = m g [s'' (Pi tau)_y - s'^2 curvature (Pi n_out)_y]   ((Pi tau)_y = 0 here).

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> eq = equilibrium(RobotParams(), "waist")
>>> (eq.theta, eq.phi, round(eq.torque, 12), eq.stable)
(0.0, 0.0, 0.0, False)
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import ROLLING_SIGN_SCALE, GeneralizedModel
from butterfly_mj.model.params import RobotParams

__all__ = ["NAMED_EQUILIBRIA", "Equilibrium", "equilibrium", "equilibrium_family",
           "equilibrium_phi", "linearize"]  # fmt: skip

Array = NDArray[np.float64]

#: The named equilibria: ball angle phi [rad]. ``waist``: the ball in the top waist's dip, the
#: plates' long axis horizontal (the rest state q = 0 every start from rest uses); ``lobe``: the
#: ball on top of a lobe, the plates' long axis vertical.
NAMED_EQUILIBRIA = {"waist": 0.0, "lobe": 0.5 * math.pi}


@dataclasses.dataclass(frozen=True)
class Equilibrium:
    """One equilibrium of the robot at rest.

    Attributes
    ----------
    theta, phi : float
        Plate and ball angles [rad].
    torque : float
        The motor torque that holds it, u = G1 [N m].
    normal_force : float
        The in-plane normal force of the rim on the ball [N] (m g at every equilibrium).
    eigenvalues : ndarray, shape (4,), complex
        Of the linearisation with the torque held at ``torque`` [1/s].
    """

    theta: float
    phi: float
    torque: float
    normal_force: float
    eigenvalues: NDArray[np.complex128]

    @property
    def state(self) -> Array:
        """(theta, phi, 0, 0), shape (4,)."""
        return np.array([self.theta, self.phi, 0.0, 0.0])

    @property
    def stable(self) -> bool:
        """Whether every eigenvalue of the held-torque linearisation has Re < 0 (never, for a
        conservative robot: its eigenvalues come in +- pairs)."""
        return bool(np.all(self.eigenvalues.real < 0.0))

    def describe(self) -> dict[str, Any]:
        """JSON-ready: the angles, the torque, F_n and the open-loop eigenvalues."""
        return {
            "theta": self.theta,
            "phi": self.phi,
            "torque": self.torque,
            "normal_force_N": self.normal_force,
            "open_loop_eigenvalues": [[float(e.real), float(e.imag)] for e in self.eigenvalues],
            "open_loop_stable": self.stable,
        }


def equilibrium_phi(where: str | float) -> float:
    """The ball angle [rad] of ``where``: a name of :data:`NAMED_EQUILIBRIA` or a finite angle
    (a number or its text); anything else is refused, naming ``--equilibrium``."""
    if isinstance(where, str):
        if where in NAMED_EQUILIBRIA:
            return NAMED_EQUILIBRIA[where]
        try:
            where = float(where)
        except ValueError:
            names = ", ".join(NAMED_EQUILIBRIA)
            raise UserInputError(
                f"--equilibrium: expected one of {names} or a ball angle phi [rad], got {where!r}"
            ) from None
    if not math.isfinite(where):
        raise UserInputError(f"--equilibrium: the ball angle must be finite, got {where!r}")
    return float(where)


def linearize(
    params: RobotParams, theta: float, phi: float, model: GeneralizedModel | None = None
) -> tuple[Array, Array]:
    """The analytic linearisation at the equilibrium (theta, phi) with its holding torque.

    Returns
    -------
    A : ndarray, shape (4, 4)
        d(x')/dx of the state (theta, phi, theta', phi') [1/s, 1/s^2].
    B : ndarray, shape (4,)
        d(x')/du [1/(N m s), rad/(N m s^2)].
    """
    model = model or GeneralizedModel(params)
    geo = model.geometry.evaluate(np.array(phi))
    c, s = math.cos(theta), math.sin(theta)
    rx, ry = geo.rho.tolist()
    tx, ty = geo.tau.tolist()
    nx, ny = geo.n.tolist()
    ds, dds, curv = float(geo.ds), float(geo.dds), float(geo.curvature)
    mg = model.constants.mg
    tau_world = (c * tx - s * ty, s * tx + c * ty)
    hessian = np.array(
        [
            [-mg * (s * rx + c * ry), mg * ds * tau_world[0]],
            [mg * ds * tau_world[0],
             mg * (dds * tau_world[1] - ds * ds * curv * (s * nx + c * ny))],
        ]
    )  # fmt: skip
    M = model.mass_matrix(np.array(phi), geo)
    M_inv = np.linalg.inv(M)
    damping = np.zeros((2, 2))  # d Q_diss / d q' at rest (dissipation_terms)
    k = model.constants
    if k.dissipative:
        spin = ds / k.radius
        damping -= k.ball_damping * np.array([[1.0, -spin], [-spin, spin * spin]])
        fn0 = mg * tau_world[0]  # the normal share of gravity at rest (dissipation_terms' fn0)
        damping[1, 1] -= k.rolling_resistance * spin * spin / ROLLING_SIGN_SCALE * fn0
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2:, :2] = -M_inv @ hessian
    A[2:, 2:] = M_inv @ damping
    B = np.concatenate([[0.0, 0.0], M_inv[:, 0]])
    return A, B


def equilibrium(params: RobotParams, where: str | float = "waist") -> Equilibrium:
    """The equilibrium with the ball at ``where``: a name of :data:`NAMED_EQUILIBRIA` or a ball
    angle phi [rad].

    Raises
    ------
    UserInputError
        If ``where`` is neither.
    """
    phi = equilibrium_phi(where)
    model = GeneralizedModel(params)
    tx, ty = model.geometry.evaluate(np.array(phi)).tau.tolist()
    theta = math.atan2(-ty, tx)
    theta = 0.0 if abs(theta) < 1e-15 else theta
    torque = float(model.gravity(theta, phi)[0])
    A, _ = linearize(params, theta, phi, model)
    c, s = math.cos(theta), math.sin(theta)
    normal = model.constants.mg * (c * tx - s * ty)  # F_n at rest (dissipation_terms' fn0)
    return Equilibrium(theta, phi, torque, normal, np.linalg.eigvals(A))


def equilibrium_family(params: RobotParams, n: int = 73) -> list[Equilibrium]:
    """The equilibria at ``n`` ball angles over one lap [-pi, pi)."""
    return [equilibrium(params, float(phi)) for phi in np.linspace(-np.pi, np.pi, n, False)]
