"""Cumulative integrals of closed-form integrands, exact to rounding.

``scipy.integrate.cumulative_simpson`` works on samples and is only O(h^4) accurate; the
integrands here (arc length, the zero dynamics' exponents) can be evaluated anywhere, so a
composite Gauss-Legendre rule on each grid interval gives machine precision with one vectorised
call. No library offers that cumulative form, hence this helper.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import roots_legendre

__all__ = ["cumulative_integral"]

Array = NDArray[np.float64]


def cumulative_integral(
    integrand: Callable[[Array], Array],
    x: ArrayLike,
    *,
    max_width: float = 0.05,
    order: int = 16,
) -> Array:
    """Integral of ``integrand`` from ``x[0]`` to each ``x[i]`` for increasing ``x``.

    Parameters
    ----------
    integrand : callable
        Vectorised function of an array (any shape) returning the same shape (or shape + (k,)
        for k integrands at once).
    x : array_like, shape (n,)
        Non-decreasing abscissae.
    max_width : float
        Largest sub-interval width of the composite rule.
    order : int
        Gauss-Legendre nodes per sub-interval.

    Returns
    -------
    ndarray, shape (n,) or (n, k)
    """
    x = np.asarray(x, dtype=float)
    gaps = np.diff(x)
    if np.any(gaps < 0):
        raise ValueError("x: must be non-decreasing")
    n_sub = np.maximum(1, np.ceil(gaps / max_width).astype(int))
    owner = np.repeat(np.arange(gaps.size), n_sub)
    first = np.repeat(np.cumsum(n_sub) - n_sub, n_sub)
    k = np.arange(owner.size) - first
    width = gaps[owner] / n_sub[owner]
    lo = x[owner] + k * width
    nodes, weights = roots_legendre(order)
    pts = (lo + 0.5 * width)[:, None] + 0.5 * width[:, None] * nodes[None, :]
    values = np.asarray(integrand(pts), dtype=float)
    piece = 0.5 * np.einsum("s,sq...,q->s...", width, values, weights)
    per_gap = np.zeros((gaps.size,) + piece.shape[1:])
    np.add.at(per_gap, owner, piece)
    return np.concatenate([np.zeros((1,) + piece.shape[1:]), np.cumsum(per_gap, axis=0)])
