"""Equations of motion of the Butterfly Robot, derived independently of the report's print.

Two models (Sec. 2.2-2.4), both Lagrangian, with the conventions of DESIGN.md:

Generalized coordinates q = (theta, phi)
    ``M(phi) q'' + C(q, q') q' + G(q) = [u, 0]``. The ball centre in the world is
    ``Pi(theta) rho(phi)``, its spin is ``theta' - s' phi' / R`` (rolling without slip; the report's
    eq. 2.24 has ``theta' + phi'``, erratum 2) and the potential ``V = m g (Pi rho)_y``. Hence

    * ``M11 = J_p + J_b + m rho.rho``, ``M12 = s' (m x1 - J_b / R)``, ``M22 = (m + J_b/R^2) s'^2``;
    * ``G1 = m g (Pi J rho)_y``, ``G2 = m s' g . (Pi tau)`` (erratum 3: the factor s').

Excessive coordinates q = (theta, s, w, psi)
    The ball centre is ``rho(s) + w n_out(s)`` in the plate frame (w > 0: the ball lifts off),
    psi is the ball's rotation relative to the plates. The constraints w = 0 and
    ``s' + R psi' = 0`` (eq. 2.20) enter with multipliers ``lambda = (F_n, F_s)``:
    ``M q'' + h + dV/dq = Q + W^T lambda``. F_n > 0 means the plates push the ball outward
    (compression); F_s is the friction force on the ball along tau.

Everything is vectorised: a generalized state is an array of shape ``(..., 4)`` ordered
(theta, phi, theta', phi') [rad, rad, rad/s, rad/s]; torques broadcast against ``(...)``.
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.model import rim
from butterfly_mj.model.geometry import GeometryAt, RimGeometry
from butterfly_mj.model.params import RobotParams
from butterfly_mj.model.xp import VECTOR

__all__ = [
    "InertiaConstants",
    "ROLLING_SIGN_SCALE",
    "dissipation_terms",
    "drift_and_input",
    "geometry_columns",
    "GeneralizedModel",
    "ExcessiveModel",
    "contact_forces",
    "ball_kinematics",
]

Array = NDArray[np.float64]


@dataclasses.dataclass(frozen=True)
class InertiaConstants:
    """The parameter combinations the generalized model needs.

    Attributes
    ----------
    m, mg : ball mass [kg] and weight [N];
    i0 : J_p + J_b [kg m^2], M11 without the ball's orbital part;
    jb_over_r : J_b / R [kg m];
    m_eff : m + J_b / R^2 [kg], translational plus rolling inertia of the ball;
    radius : R [m], the rolling radius;
    ball_damping [N m s/rad], rolling_resistance [m] : the dissipation (RobotParams);
    dissipative : True when either is nonzero (else the conservative equations run unchanged).
    """

    m: float
    mg: float
    i0: float
    jb_over_r: float
    m_eff: float
    radius: float = 1.0
    ball_damping: float = 0.0
    rolling_resistance: float = 0.0
    dissipative: bool = False

    @classmethod
    def of(cls, p: RobotParams) -> InertiaConstants:
        R = p.effective_radius
        return cls(
            p.m, p.m * p.g, p.J_p + p.J_b, p.J_b / R, p.m + p.J_b / R**2,
            R, p.ball_damping, p.rolling_resistance, p.dissipative,
        )  # fmt: skip


#: Relative spin [rad/s] over which the rolling resistance's sign is smoothed (tanh): MuJoCo's
#: rolling friction is a soft constraint too, and a discontinuous sign would stall solve_ivp.
ROLLING_SIGN_SCALE = 0.01


def dissipation_terms(
    k: InertiaConstants, geo: tuple[Any, ...], theta: Any, dtheta: Any, dphi: Any, xp
) -> tuple[Any, Any, Any, Any, Any]:
    """The dissipation in the generalized equations: ``(Q_theta, Q_phi, e, fn0, fn_theta)``.

    The viscous spin damping gives the generalized forces (Q_theta, Q_phi) of the Rayleigh
    function (ball_damping / 2) omega_b^2, omega_b = theta' - s' phi' / R. The rolling
    resistance is the torque -rolling_resistance * F_n * sign(psi') on the ball's spin psi'
    = -s' phi' / R relative to the plates (smoothed, :data:`ROLLING_SIGN_SCALE`); its
    generalized force on phi is ``e * F_n``, and the normal force is affine in theta'' (the
    ball's Newton law along n_out, where phi'' has no share since tau . n_out = 0):
    ``F_n = fn0 + fn_theta * theta''``.
    """
    ds, dds, x1, x3, x5, x10, rx, ry, tx, ty, curvature = geo
    R = k.radius
    spin_rate = ds * dphi / R  # s' / R: minus the spin relative to the plates
    omega = dtheta - spin_rate
    q_theta = -k.ball_damping * omega
    q_phi = k.ball_damping * omega * ds / R
    e = -k.rolling_resistance * xp.tanh(spin_rate / ROLLING_SIGN_SCALE) * ds / R
    s_dot = ds * dphi
    c, s = xp.cos(theta), xp.sin(theta)
    turning = dtheta * dtheta * (rx * ty - ry * tx) + 2.0 * dtheta * s_dot  # plates turning
    fn0 = k.m * (turning - s_dot * s_dot * curvature) + k.mg * (c * tx - s * ty)
    return q_theta, q_phi, e, fn0, k.m * (rx * tx + ry * ty)


def mass_entries(k: InertiaConstants, ds: Any, x1: Any, x10: Any) -> tuple[Any, Any, Any]:
    """(M11, M12, M22) of M(phi) from the geometry at phi [kg m^2]."""
    return k.i0 + k.m * x10, ds * (k.m * x1 - k.jb_over_r), k.m_eff * ds * ds


def mass_derivative_entries(
    k: InertiaConstants, ds: Any, dds: Any, x1: Any, x3: Any, x5: Any
) -> tuple[Any, Any, Any]:
    """(dM11, dM12, dM22) of dM/dphi from the geometry at phi."""
    return (
        2 * k.m * ds * x5,
        dds * (k.m * x1 - k.jb_over_r) + k.m * ds * ds * x3,
        2 * k.m_eff * ds * dds,
    )


def drift_and_input(
    k: InertiaConstants,
    geo: tuple[Any, ...],
    theta: Any,
    dtheta: Any,
    dphi: Any,
    xp: SimpleNamespace,
) -> tuple[Any, Any, Any, Any]:
    """Accelerations q'' = a0 + b u of the generalized model: (a0_theta, a0_phi, b_theta, b_phi).

    The one implementation of ``M q'' + C q' + G = [u, 0]`` solved for q'', written against
    ``xp`` so that it serves one state in Python floats (``SCALAR``, the controller's hot path)
    and arrays of states (``VECTOR``).

    With dissipation (:func:`dissipation_terms`) the generalized forces join the right-hand
    side, and the rolling resistance's share ``e * fn_theta * theta''`` moves to the left: the
    second row's theta'' coefficient becomes ``M21 - e * fn_theta`` (so q'' stays affine in u).

    Parameters
    ----------
    geo : tuple
        (ds, dds, x1, x3, x5, x10, rho_x, rho_y, tau_x, tau_y, curvature) at phi (floats or
        arrays; :func:`geometry_columns`).
    """
    ds, dds, x1, x3, x5, x10, rx, ry, tx, ty, _ = geo
    m11, m12, m22 = mass_entries(k, ds, x1, x10)
    d11, d12, d22 = mass_derivative_entries(k, ds, dds, x1, x3, x5)
    c, s = xp.cos(theta), xp.sin(theta)
    r1 = -(d11 * dtheta * dphi + d12 * dphi * dphi) - k.mg * (c * rx - s * ry)
    r2 = -(-0.5 * d11 * dtheta * dtheta + 0.5 * d22 * dphi * dphi) - k.mg * ds * (s * tx + c * ty)
    if not k.dissipative:
        det = m11 * m22 - m12 * m12
        return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det, m22 / det, -m12 / det
    q_theta, q_phi, e, fn0, fn_theta = dissipation_terms(k, geo, theta, dtheta, dphi, xp)
    r1 = r1 + q_theta
    r2 = r2 + q_phi + e * fn0
    m21 = m12 - e * fn_theta
    det = m11 * m22 - m12 * m21
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m21 * r1) / det, m22 / det, -m21 / det


def geometry_columns(geo: GeometryAt) -> tuple[Array, ...]:
    """The geometry tuple :func:`drift_and_input` takes, from evaluated geometry."""
    return (
        geo.ds, geo.dds, geo.x1, geo.x3, geo.x5, geo.x10,
        geo.rho[..., 0], geo.rho[..., 1], geo.tau[..., 0], geo.tau[..., 1], geo.curvature,
    )  # fmt: skip


class GeneralizedModel:
    """The model in generalized coordinates (theta, phi).

    Parameters
    ----------
    params : RobotParams
    geometry : RimGeometry, optional
        Defaults to the cached geometry of ``params``.
    """

    def __init__(self, params: RobotParams, geometry: RimGeometry | None = None) -> None:
        self.params = params
        self.geometry = geometry or RimGeometry.from_params(params)
        self.constants = InertiaConstants.of(params)

    # ------------------------------------------------------------------ matrices
    def mass_matrix(self, phi: ArrayLike, geo: GeometryAt | None = None) -> Array:
        """M(phi), shape ``S + (2, 2)`` [kg m^2]."""
        geo = geo or self.geometry.evaluate(phi)
        m11, m12, m22 = mass_entries(self.constants, geo.ds, geo.x1, geo.x10)
        return _sym2(m11, m12, m22)

    def mass_matrix_derivative(self, phi: ArrayLike, geo: GeometryAt | None = None) -> Array:
        """dM/dphi, shape ``S + (2, 2)``."""
        geo = geo or self.geometry.evaluate(phi)
        return _sym2(
            *mass_derivative_entries(self.constants, geo.ds, geo.dds, geo.x1, geo.x3, geo.x5)
        )

    def coriolis(self, phi: ArrayLike, dtheta: ArrayLike, dphi: ArrayLike, geo=None) -> Array:
        """C(q, q') q', shape ``S + (2,)`` [N m]."""
        geo = geo or self.geometry.evaluate(phi)
        dM = self.mass_matrix_derivative(phi, geo)
        dtheta, dphi = np.asarray(dtheta, float), np.asarray(dphi, float)
        h1 = dM[..., 0, 0] * dtheta * dphi + dM[..., 0, 1] * dphi**2
        h2 = -0.5 * dM[..., 0, 0] * dtheta**2 + 0.5 * dM[..., 1, 1] * dphi**2
        return np.stack([h1, h2], axis=-1)

    def gravity(self, theta: ArrayLike, phi: ArrayLike, geo: GeometryAt | None = None) -> Array:
        """G(q) = dV/dq, shape ``S + (2,)`` [N m]."""
        geo = geo or self.geometry.evaluate(phi)
        c, s = np.cos(theta), np.sin(theta)
        mg = self.constants.mg
        g1 = mg * (c * geo.rho[..., 0] - s * geo.rho[..., 1])
        g2 = mg * geo.ds * (s * geo.tau[..., 0] + c * geo.tau[..., 1])
        return np.stack([g1, g2], axis=-1)

    # ------------------------------------------------------------------ energy
    def potential_energy(self, theta: ArrayLike, phi: ArrayLike, geo=None) -> Array:
        """V = m g (Pi(theta) rho)_y [J] (zero at the hinge height)."""
        geo = geo or self.geometry.evaluate(phi)
        return self.constants.mg * (
            np.sin(theta) * geo.rho[..., 0] + np.cos(theta) * geo.rho[..., 1]
        )

    def energy(self, state: ArrayLike) -> Array:
        """Total energy T + V [J] of states of shape ``(..., 4)``."""
        x = np.asarray(state, dtype=float)
        geo = self.geometry.evaluate(x[..., 1])
        M = self.mass_matrix(x[..., 1], geo)
        v = x[..., 2:]
        kinetic = 0.5 * np.einsum("...i,...ij,...j->...", v, M, v)
        return kinetic + self.potential_energy(x[..., 0], x[..., 1], geo)

    # ------------------------------------------------------------------ dynamics
    def ball_acceleration(self, state: ArrayLike, ddtheta: ArrayLike) -> Array:
        """phi'' when the plates' motion is prescribed (theta'' given): the ball's equation, the
        input-free second row M21 theta'' + M22 phi'' + h2 + G2 = 0, shape ``(...)``."""
        x = np.asarray(state, dtype=float)
        theta, phi, dtheta, dphi = np.moveaxis(x, -1, 0)
        geo = self.geometry.evaluate(phi)
        M = self.mass_matrix(phi, geo)
        rhs = self.coriolis(phi, dtheta, dphi, geo)[..., 1] + self.gravity(theta, phi, geo)[..., 1]
        m21 = M[..., 1, 0]
        if self.constants.dissipative:
            _, q_phi, e, fn0, fn_theta = self._dissipation(geo, theta, dtheta, dphi)
            rhs, m21 = rhs - q_phi - e * fn0, m21 - e * fn_theta
        return -(m21 * np.asarray(ddtheta, float) + rhs) / M[..., 1, 1]

    def _dissipation(self, geo: GeometryAt, theta, dtheta, dphi) -> tuple[Array, ...]:
        """:func:`dissipation_terms` on evaluated geometry."""
        cols = geometry_columns(geo)
        return dissipation_terms(self.constants, cols, theta, dtheta, dphi, VECTOR)

    def inverse_torque(self, state: ArrayLike, ddtheta: ArrayLike) -> Array:
        """The plate torque that gives the plates the acceleration ``ddtheta`` [N m] (first row,
        with the ball's phi'' of :meth:`ball_acceleration`)."""
        x = np.asarray(state, dtype=float)
        theta, phi, dtheta, dphi = np.moveaxis(x, -1, 0)
        geo = self.geometry.evaluate(phi)
        M = self.mass_matrix(phi, geo)
        ddphi = self.ball_acceleration(x, ddtheta)
        bias = self.coriolis(phi, dtheta, dphi, geo)[..., 0] + self.gravity(theta, phi, geo)[..., 0]
        if self.constants.dissipative:
            bias = bias - self._dissipation(geo, theta, dtheta, dphi)[0]
        return M[..., 0, 0] * np.asarray(ddtheta, float) + M[..., 0, 1] * ddphi + bias

    def split_dynamics(self, state: ArrayLike) -> tuple[Array, Array]:
        """Drift and input parts of the accelerations: q'' = a0 + b u.

        Returns
        -------
        a0, b : ndarray, shape ``(..., 2)``
            Accelerations at u = 0 and their derivative with respect to u.
        """
        x = np.asarray(state, dtype=float)
        theta, phi, dtheta, dphi = np.moveaxis(x, -1, 0)
        cols = geometry_columns(self.geometry.evaluate(phi))
        a_th, a_ph, b_th, b_ph = drift_and_input(self.constants, cols, theta, dtheta, dphi, VECTOR)
        return np.stack([a_th, a_ph], axis=-1), np.stack([b_th, b_ph], axis=-1)

    def accelerations(
        self, state: ArrayLike, torque: ArrayLike = 0.0, *, lock: str | None = None
    ) -> Array:
        """(theta'', phi'') of states ``(..., 4)`` under plate torque ``u`` [N m].

        ``lock="theta"`` holds the plates (theta'' = 0), ``lock="phi"`` glues the ball to the
        plates (phi'' = 0); the torque then acts on the remaining coordinate only.
        """
        if lock is None:
            a0, b = self.split_dynamics(state)
            return a0 + b * np.asarray(torque, dtype=float)[..., None]
        x = np.asarray(state, dtype=float)
        theta, phi, dtheta, dphi = np.moveaxis(x, -1, 0)
        geo = self.geometry.evaluate(phi)
        M = self.mass_matrix(phi, geo)
        rhs = -self.coriolis(phi, dtheta, dphi, geo) - self.gravity(theta, phi, geo)
        zero = np.zeros_like(phi)
        if lock == "theta":
            return np.stack([zero, self.ball_acceleration(x, zero)], axis=-1)
        if lock == "phi":
            if self.constants.dissipative:
                rhs = rhs + np.stack(self._dissipation(geo, theta, dtheta, dphi)[:2], axis=-1)
            return np.stack([(rhs[..., 0] + torque) / M[..., 0, 0], zero], axis=-1)
        raise ValueError(f"lock: expected None, 'theta' or 'phi', got {lock!r}")


def _sym2(a: Array, b: Array, c: Array) -> Array:
    """Stacked symmetric 2x2 matrices [[a, b], [b, c]], shape ``S + (2, 2)``."""
    return np.stack([np.stack([a, b], axis=-1), np.stack([b, c], axis=-1)], axis=-2)


class ExcessiveModel:
    """The constrained model in excessive coordinates q = (theta, s, w, psi).

    Parameters
    ----------
    params : RobotParams
    geometry : RimGeometry, optional
    """

    #: Names of the optional lock rows (extra holonomic constraints).
    LOCKS = ("theta", "ball")

    def __init__(self, params: RobotParams, geometry: RimGeometry | None = None) -> None:
        self.params = params
        self.geometry = geometry or RimGeometry.from_params(params)
        self.radius = params.effective_radius

    def constraint_matrix(self, lock: str | None = None) -> Array:
        """W of eq. 2.20 (rows: contact w' = 0, rolling s' + R psi' = 0) plus a lock row:
        ``"theta"`` holds the plates, ``"ball"`` holds s (with rolling, the ball is glued)."""
        rows = [[0.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, self.radius]]
        if lock == "theta":
            rows.append([1.0, 0.0, 0.0, 0.0])
        elif lock == "ball":
            rows.append([0.0, 1.0, 0.0, 0.0])
        elif lock is not None:
            raise ValueError(f"lock: expected None, 'theta' or 'ball', got {lock!r}")
        return np.array(rows)

    def _geometry_at_s(self, s: Array) -> GeometryAt:
        return self.geometry.evaluate(self.geometry.phi_of_s(s))

    def mass_matrix_and_partials(
        self, s: ArrayLike, w: ArrayLike, geo: GeometryAt | None = None
    ) -> tuple[Array, Array, Array]:
        """M(s, w) and its partial derivatives dM/ds, dM/dw, each of shape ``S + (4, 4)``."""
        s, w = np.asarray(s, float), np.asarray(w, float)
        geo = geo or self._geometry_at_s(s)
        p = self.params
        m = p.m
        c, c_s = geo.curvature, geo.dcurvature_ds
        x1, x3, x5, x6, x10 = geo.x1, geo.x3, geo.x5, geo.x6, geo.x10
        a = 1.0 + w * c  # speed of the offset point per unit s
        shape = np.broadcast(s, w).shape
        M = np.zeros(shape + (4, 4))
        Ms = np.zeros_like(M)
        Mw = np.zeros_like(M)

        def put(mat: Array, i: int, j: int, value: Array | float) -> None:
            mat[..., i, j] = value
            mat[..., j, i] = value

        put(M, 0, 0, p.J_p + p.J_b + m * (x10 - 2 * w * x1 + w**2))
        put(M, 0, 1, m * a * (x1 - w))
        put(M, 0, 2, m * x5)
        put(M, 0, 3, p.J_b)
        put(M, 1, 1, m * a**2)
        put(M, 2, 2, m)
        put(M, 3, 3, p.J_b)
        a_s = w * c_s
        put(Ms, 0, 0, m * (2 * x5 - 2 * w * x3))
        put(Ms, 0, 1, m * (a_s * (x1 - w) + a * x3))
        put(Ms, 0, 2, m * (1.0 + x6))
        put(Ms, 1, 1, 2 * m * a * a_s)
        put(Mw, 0, 0, m * (2 * w - 2 * x1))
        put(Mw, 0, 1, m * (c * (x1 - w) - a))
        put(Mw, 1, 1, 2 * m * a * c)
        return M, Ms, Mw

    def generalized_forces(self, q: Array, dq: Array) -> tuple[Array, Array]:
        """Mass matrix and ``h + dV/dq`` (Coriolis/centrifugal plus gravity), shapes
        ``S + (4, 4)`` and ``S + (4,)``, for coordinates and rates of shape ``S + (4,)``."""
        theta, s, w = q[..., 0], q[..., 1], q[..., 2]
        geo = self._geometry_at_s(s)
        M, Ms, Mw = self.mass_matrix_and_partials(s, w, geo)
        Mdot = Ms * dq[..., 1, None, None] + Mw * dq[..., 2, None, None]
        h = np.einsum("...ij,...j->...i", Mdot, dq)
        h[..., 1] -= 0.5 * np.einsum("...i,...ij,...j->...", dq, Ms, dq)
        h[..., 2] -= 0.5 * np.einsum("...i,...ij,...j->...", dq, Mw, dq)
        p = self.params
        mg = p.m * p.g
        ct, st = np.cos(theta), np.sin(theta)
        rb = geo.rho + w[..., None] * geo.n
        a = 1.0 + w * geo.curvature
        h[..., 0] += mg * (ct * rb[..., 0] - st * rb[..., 1])
        h[..., 1] += mg * a * (st * geo.tau[..., 0] + ct * geo.tau[..., 1])
        h[..., 2] += mg * (st * geo.n[..., 0] + ct * geo.n[..., 1])
        return M, h

    def solve(
        self,
        q: ArrayLike,
        dq: ArrayLike,
        torque: ArrayLike = 0.0,
        *,
        lock: str | None = None,
        constraint_error: ArrayLike | None = None,
        baumgarte: tuple[float, float] = (0.0, 0.0),
    ) -> tuple[Array, Array]:
        """Accelerations and multipliers of the constrained model.

        Solves ``M q'' - W^T lambda = Q - h - dV/dq`` with
        ``W q'' = -2 zeta omega W q' - omega^2 c(q)`` (Baumgarte stabilisation).

        Parameters
        ----------
        q, dq : array_like, shape ``S + (4,)``
            (theta, s, w, psi) [rad, m, m, rad] and their rates.
        torque : array_like, shape ``S``
            Plate torque u [N m].
        lock : {None, "theta", "ball"}
            Optional extra constraint (see :meth:`constraint_matrix`).
        constraint_error : array_like, shape ``S + (k,)``, optional
            Position-level violation c(q) of each constraint row (zero if omitted).
        baumgarte : (zeta, omega)
            Damping ratio [-] and natural frequency [rad/s] of the constraint stabilisation.

        Returns
        -------
        ddq : ndarray, shape ``S + (4,)``
        lam : ndarray, shape ``S + (k,)``
            (F_n, F_s [, lock force]) [N, N, N m or N].
        """
        q, dq = np.asarray(q, float), np.asarray(dq, float)
        W = self.constraint_matrix(lock)
        k = W.shape[0]
        M, h = self.generalized_forces(q, dq)
        shape = M.shape[:-2]
        kkt = np.zeros(shape + (4 + k, 4 + k))
        kkt[..., :4, :4] = M
        kkt[..., :4, 4:] = -W.T
        kkt[..., 4:, :4] = W
        rhs = np.zeros(shape + (4 + k,))
        rhs[..., :4] = -h
        rhs[..., 0] += torque
        p = self.params
        if p.ball_damping > 0:  # the torque -c omega_b on the ball's spin theta' + psi'
            drag = p.ball_damping * (dq[..., 0] + dq[..., 3])
            rhs[..., 0] -= drag
            rhs[..., 3] -= drag
        if p.rolling_resistance > 0:  # -mu F_n sign(psi') on psi: F_n = lambda_0 moves left
            kkt[..., 3, 4] += p.rolling_resistance * np.tanh(dq[..., 3] / ROLLING_SIGN_SCALE)
        zeta, omega = baumgarte
        rhs[..., 4:] = -2 * zeta * omega * np.einsum("ij,...j->...i", W, dq)
        if constraint_error is not None:
            rhs[..., 4:] -= omega**2 * np.asarray(constraint_error, float)
        sol = np.linalg.solve(kkt, rhs[..., None])[..., 0]
        return sol[..., :4], sol[..., 4:]

    def energy(self, q: ArrayLike, dq: ArrayLike) -> Array:
        """T + V [J] for coordinates and rates of shape ``S + (4,)``."""
        q, dq = np.asarray(q, float), np.asarray(dq, float)
        geo = self._geometry_at_s(q[..., 1])
        M, _, _ = self.mass_matrix_and_partials(q[..., 1], q[..., 2], geo)
        rb = geo.rho + q[..., 2, None] * geo.n
        th = q[..., 0]
        V = self.params.m * self.params.g * (np.sin(th) * rb[..., 0] + np.cos(th) * rb[..., 1])
        return 0.5 * np.einsum("...i,...ij,...j->...", dq, M, dq) + V

    def from_generalized(self, state: ArrayLike, psi: ArrayLike = 0.0) -> tuple[Array, Array]:
        """Excessive coordinates and rates of generalized states (w = 0, rolling without slip).

        Returns
        -------
        q, dq : ndarray, shape ``(..., 4)``
        """
        x = np.asarray(state, dtype=float)
        theta, phi, dtheta, dphi = np.moveaxis(x, -1, 0)
        geo = self.geometry.evaluate(phi)
        ds = geo.ds * dphi
        zero = np.zeros_like(phi)
        q = np.stack([theta, geo.s, zero, zero + psi], axis=-1)
        dq = np.stack([dtheta, ds, zero, -ds / self.radius], axis=-1)
        return q, dq

    def to_generalized(self, q: ArrayLike, dq: ArrayLike) -> Array:
        """Generalized states (theta, phi, theta', phi') of excessive coordinates."""
        q, dq = np.asarray(q, float), np.asarray(dq, float)
        phi = self.geometry.phi_of_s(q[..., 1])
        ds = self.geometry.evaluate(phi).ds
        return np.stack([q[..., 0], phi, dq[..., 0], dq[..., 1] / ds], axis=-1)


def contact_forces(
    model: ExcessiveModel,
    state: ArrayLike,
    torque: ArrayLike = 0.0,
    *,
    lock: str | None = None,
) -> tuple[Array, Array]:
    """Contact forces the Lagrange model predicts for given states and torques.

    Parameters
    ----------
    model : ExcessiveModel
    state : array_like, shape ``(..., 4)``
        Generalized states (theta, phi, theta', phi'); the ball is taken in contact and rolling.
    torque : array_like, shape ``(...)``
        Plate torque u [N m] (ignored when ``lock="theta"``, which holds the plates).
    lock : {None, "theta", "ball"}

    Returns
    -------
    F_n, F_s : ndarray, shape ``(...)``
        Normal force on the ball along n_out [N] (> 0: contact in compression) and friction
        force on the ball along tau [N], summed over both plates.
    """
    q, dq = model.from_generalized(state)
    _, lam = model.solve(q, dq, torque, lock=lock)
    return lam[..., 0], lam[..., 1]


def ball_kinematics(
    model: GeneralizedModel, state: ArrayLike, accelerations: ArrayLike
) -> dict[str, Array]:
    """World-frame acceleration of the ball centre and Frenet axes, from (theta, phi) motion.

    Used for Newton's-law checks of the multipliers. Shapes: ``(..., 2)`` vectors.

    Returns
    -------
    dict with ``acc`` (ball-centre acceleration [m/s^2]), ``tau`` and ``n`` (world-frame Frenet
    axes), ``s_ddot`` (arc-length acceleration [m/s^2]).
    """
    x = np.asarray(state, float)
    acc2 = np.asarray(accelerations, float)
    theta, phi, dtheta, dphi = np.moveaxis(x, -1, 0)
    ddtheta, ddphi = acc2[..., 0], acc2[..., 1]
    geo = model.geometry.evaluate(phi)
    rho, tau, n = geo.rho, geo.tau, geo.n
    s_dot = geo.ds * dphi
    s_ddot = geo.dds * dphi**2 + geo.ds * ddphi
    J = rim.rotate_left
    rho_t = s_dot[..., None] * tau
    rho_tt = s_ddot[..., None] * tau + (s_dot**2)[..., None] * geo.kappa
    body = (
        ddtheta[..., None] * J(rho)
        - (dtheta**2)[..., None] * rho
        + 2 * dtheta[..., None] * J(rho_t)
        + rho_tt
    )
    c, s = np.cos(theta), np.sin(theta)

    def world(v: Array) -> Array:
        return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)

    return {"acc": world(body), "tau": world(tau), "n": world(n), "s_ddot": s_ddot}
