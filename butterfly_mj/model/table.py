"""Columns tabulated over one period on a uniform grid, with a float fast path for one abscissa.

A periodic :class:`scipy.interpolate.CubicSpline` evaluates many points well, but for one point
its per-call overhead costs more than the arithmetic. :meth:`PeriodicTable.row` reads the
spline's own piecewise-cubic coefficients on the uniform grid instead (one row lookup and one
small matrix-vector product), which is what the per-step hot paths (the transverse controller,
the ball estimator) need. Both give the same numbers to rounding.

Example
-------
>>> import numpy as np
>>> x = np.linspace(0.0, 2 * np.pi, 65)
>>> table = PeriodicTable(0.0, 2 * np.pi, np.column_stack([np.sin(x), np.cos(x)]))
>>> bool(np.allclose(table.row(1.0), table(np.array(1.0)), atol=1e-14))
True
>>> bool(np.allclose(table(np.array([1.0, 7.0])), table.spline([1.0, 7.0 - 2 * np.pi]), atol=1e-14))
True
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

__all__ = ["PeriodicTable"]

Array = NDArray[np.float64]


class PeriodicTable:
    """Periodic cubic spline of ``k`` columns sampled on a uniform grid.

    Parameters
    ----------
    x0 : float
        Abscissa of the first sample.
    period : float
        Length of one period (> 0).
    values : ndarray, shape (n + 1, k)
        Samples at ``x0 + period * i / n``, i = 0..n; the last row is replaced by the first (the
        table closes on itself).
    """

    def __init__(self, x0: float, period: float, values: ArrayLike) -> None:
        table = np.array(values, dtype=float)
        if table.ndim != 2 or table.shape[0] < 3 or not period > 0:
            raise ValueError("PeriodicTable: need values of shape (n + 1, k), n >= 2, period > 0")
        table[-1] = table[0]
        n = table.shape[0] - 1
        self.x0, self.period = float(x0), float(period)
        self.spline = CubicSpline(np.linspace(0.0, period, n + 1), table, bc_type="periodic")
        # (n, 4, k): a row's t^3, t^2, t, 1 coefficients, each a contiguous run of k columns
        self._coef = np.ascontiguousarray(np.moveaxis(self.spline.c, 0, 1))
        # (n, k, 4) for one row: a small matrix-vector product (0.7 MB more on a 2000-row,
        # 22-column table, and the single-state path keeps its rounding)
        self._rows = np.ascontiguousarray(np.moveaxis(self.spline.c, 0, 2))
        self._h = period / n
        self._n = n

    def __call__(self, x: ArrayLike) -> Array:
        """The columns at ``x`` (any shape S), shape ``S + (k,)``: the spline's own cubic pieces
        in Horner form (scipy's ``PPoly.__call__`` costs about 0.1 ms a call in argument
        handling, which a sweep of a few live episodes pays twice per control period)."""
        x = np.asarray(x, dtype=float)
        return self._horner(x.reshape(-1)).reshape(x.shape + (self._coef.shape[2],))

    def columns(self, x: Array) -> Array:
        """The columns at the points ``x`` of shape (m,), columns first: shape ``(k, m)``,
        C-contiguous (the batched control laws do a few dozen operations on each column, which
        run about 1.4x faster on contiguous rows than on the strided rows of ``self(x).T``).
        The same numbers as :meth:`__call__`, bit for bit."""
        return np.ascontiguousarray(self._horner(np.asarray(x, dtype=float).reshape(-1)).T)

    def _horner(self, x: Array) -> Array:
        """The columns at the points ``x`` (m,), shape (m, k)."""
        with np.errstate(invalid="ignore"):  # inf: NaN below, without a warning
            r = np.mod(x - self.x0, self.period)
        finite = np.isfinite(r)
        if not finite.all():  # NaN rows (a diverged state) stay NaN, as scipy's do
            r = np.where(finite, r, 0.0)
        i = np.minimum((r / self._h).astype(np.intp), self._n - 1)
        t = (r - i * self._h)[:, None]
        c = self._coef.take(i, axis=0)  # (m, 4, k)
        out = c[:, 0] * t  # ((c0 t + c1) t + c2) t + c3, in place
        out += c[:, 1]
        out *= t
        out += c[:, 2]
        out *= t
        out += c[:, 3]
        if not finite.all():
            out[~finite] = np.nan
        return out

    def row(self, x: float) -> list[float]:
        """The columns at one abscissa, as Python floats."""
        r = (x - self.x0) % self.period
        i = min(int(r / self._h), self._n - 1)
        t = r - i * self._h
        return self._rows[i].dot((t * t * t, t * t, t, 1.0)).tolist()
