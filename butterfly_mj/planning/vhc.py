"""Virtual holonomic constraints theta = Theta(phi) and their named presets.

A VHC is any object with ``evaluate(phi) -> (Theta, Theta', Theta'')`` (arrays of the shape of
``phi``, rad and rad/rad^k) and ``describe() -> dict`` (name and parameters, for JSON). Every
family here satisfies Theta(phi + 2 pi) = Theta(phi) + 2 pi: the plates turn once per lap of the
ball.

Families
--------
:class:`ReportFamily`
    theta = phi + a sin(2 phi) + b sin(4 phi) (eq. 3.12).
:class:`Surov2015`
    Eq. 3.10 (Surov et al., ICRA 2015): the plates are turned so that the rim tangent at the ball
    points at the world angle epsilon = arctan(a sin(2 phi - pi)): the ball rides a nearly level
    track whose slope is a sin(2 phi - pi). Derivatives are exact, from the curvature of the
    ball-centre curve (no numerical differentiation).
:class:`FourierFamily`
    theta = phi + c0 + sum_k (a_k cos k phi + b_k sin k phi).
:class:`ArctanFamily`
    theta = phi + c1 atan(sum_k c_{k+1} sin(2 k phi)): the family the NTNU lab robot runs
    (:data:`NTNU_COEFFICIENTS`).
:class:`CallableVHC`
    A user-supplied function returning (Theta, Theta', Theta'').

Named orbits built from these families are in :mod:`butterfly_mj.planning.presets`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.model.geometry import RimGeometry

__all__ = [
    "VHC",
    "ReportFamily",
    "Surov2015",
    "FourierFamily",
    "ArctanFamily",
    "NTNU_COEFFICIENTS",
    "CallableVHC",
]

Array = NDArray[np.float64]


class VHC(Protocol):
    """What the planner needs of a virtual holonomic constraint."""

    def evaluate(self, phi: ArrayLike) -> tuple[Array, Array, Array]: ...

    def describe(self) -> dict[str, Any]: ...


@dataclasses.dataclass(frozen=True)
class ReportFamily:
    """theta = phi + a sin(2 phi) + b sin(4 phi) (eq. 3.12)."""

    a: float
    b: float

    def evaluate(self, phi: ArrayLike) -> tuple[Array, Array, Array]:
        phi = np.asarray(phi, dtype=float)
        s2, c2, s4, c4 = np.sin(2 * phi), np.cos(2 * phi), np.sin(4 * phi), np.cos(4 * phi)
        theta = phi + self.a * s2 + self.b * s4
        d1 = 1.0 + 2 * self.a * c2 + 4 * self.b * c4
        d2 = -4 * self.a * s2 - 16 * self.b * s4
        return theta, d1, d2

    def describe(self) -> dict[str, Any]:
        return {"family": "report", "a": self.a, "b": self.b}


@dataclasses.dataclass(frozen=True)
class FourierFamily:
    """theta = phi + c0 + sum_k (cos_k[k-1] cos k phi + sin_k[k-1] sin k phi)."""

    c0: float = 0.0
    cos_k: tuple[float, ...] = ()
    sin_k: tuple[float, ...] = ()

    def evaluate(self, phi: ArrayLike) -> tuple[Array, Array, Array]:
        phi = np.asarray(phi, dtype=float)
        theta = phi + self.c0
        d1 = np.ones_like(phi)
        d2 = np.zeros_like(phi)
        for k, (ca, sb) in enumerate(
            zip(
                self.cos_k + (0.0,) * max(0, len(self.sin_k) - len(self.cos_k)),
                self.sin_k + (0.0,) * max(0, len(self.cos_k) - len(self.sin_k)),
                strict=True,
            ),
            start=1,
        ):
            c, s = np.cos(k * phi), np.sin(k * phi)
            theta = theta + ca * c + sb * s
            d1 = d1 + k * (-ca * s + sb * c)
            d2 = d2 - k * k * (ca * c + sb * s)
        return theta, d1, d2

    def describe(self) -> dict[str, Any]:
        return {
            "family": "fourier",
            "c0": self.c0,
            "cos": list(self.cos_k),
            "sin": list(self.sin_k),
        }


#: (c1, ..., c5) of the VHC the NTNU lab robot runs (its published controller).
NTNU_COEFFICIENTS = (-6.926763, 0.08305011, 0.01438304, -0.002502948, -0.004531121)


@dataclasses.dataclass(frozen=True)
class ArctanFamily:
    """theta = phi + c[0] atan(g(phi)), g = sum_k c[k] sin(2 k phi) (k = 1, 2, ...); the
    derivatives exact: Theta' = 1 + c0 g' / (1 + g^2), Theta'' = c0 (g'' (1 + g^2) - 2 g g'^2)
    / (1 + g^2)^2."""

    coefficients: tuple[float, ...] = NTNU_COEFFICIENTS

    def evaluate(self, phi: ArrayLike) -> tuple[Array, Array, Array]:
        phi = np.asarray(phi, dtype=float)
        g, dg, ddg = np.zeros_like(phi), np.zeros_like(phi), np.zeros_like(phi)
        for k, c in enumerate(self.coefficients[1:], start=1):
            w = 2.0 * k
            s, co = np.sin(w * phi), np.cos(w * phi)
            g, dg, ddg = g + c * s, dg + c * w * co, ddg - c * w * w * s
        gain, q = self.coefficients[0], 1.0 + g * g
        theta = phi + gain * np.arctan(g)
        return theta, 1.0 + gain * dg / q, gain * (ddg * q - 2.0 * g * dg * dg) / (q * q)

    def describe(self) -> dict[str, Any]:
        return {"family": "arctan", "coefficients": list(self.coefficients)}


class Surov2015:
    """Eq. 3.10 with slope amplitude ``a`` on the geometry of the ball-centre curve.

    Parameters
    ----------
    a : float
        Slope amplitude (Surov et al. use -0.03).
    geometry : RimGeometry
    """

    def __init__(self, a: float, geometry: RimGeometry) -> None:
        self.a = float(a)
        self.geometry = geometry

    def evaluate(self, phi: ArrayLike) -> tuple[Array, Array, Array]:
        phi = np.asarray(phi, dtype=float)
        geo = self.geometry.evaluate(phi)
        u = self.a * np.sin(2 * phi - np.pi)  # slope of the track at the ball
        du = 2 * self.a * np.cos(2 * phi - np.pi)
        ddu = -4 * u
        eps = np.arctan(u)
        deps = du / (1 + u * u)
        ddeps = ddu / (1 + u * u) - 2 * u * du * du / (1 + u * u) ** 2
        # Theta = eps - angle(tau): the world tangent angle Theta + angle(tau) equals eps.
        raw = eps - np.arctan2(geo.tau[..., 1], geo.tau[..., 0])
        theta = phi + np.angle(np.exp(1j * (raw - phi)))
        # d angle(tau)/dphi = -s' curvature (tau turns clockwise on convex arcs).
        d1 = deps + geo.ds * geo.curvature
        d2 = ddeps + geo.dds * geo.curvature + geo.ds**2 * geo.dcurvature_ds
        return theta, d1, d2

    def describe(self) -> dict[str, Any]:
        return {"family": "surov2015", "a": self.a}


class CallableVHC:
    """Wrap a user function ``f(phi) -> (Theta, Theta', Theta'')``."""

    def __init__(
        self, func: Callable[[Array], tuple[Array, Array, Array]], name: str = "callable"
    ) -> None:
        self.func = func
        self.name = name

    def evaluate(self, phi: ArrayLike) -> tuple[Array, Array, Array]:
        phi = np.asarray(phi, dtype=float)
        out = tuple(np.broadcast_to(np.asarray(v, float), phi.shape) for v in self.func(phi))
        if len(out) != 3:
            raise ValueError("CallableVHC: the function must return (Theta, Theta', Theta'')")
        return out  # type: ignore[return-value]

    def describe(self) -> dict[str, Any]:
        return {"family": "callable", "name": self.name}
