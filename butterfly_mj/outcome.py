"""The outcome of closed-loop episodes: one verdict rule and one metrics row, for every runner.

Every runner - a single MuJoCo episode, a batched sweep, a campaign chunk of any kind, the
analytic closed loop - feeds an :class:`OutcomeRecorder` with what it measured at its control
instants (the transverse norm, the contact normal force, the slip speed, the torque) and ends it
with each episode's end reason; :meth:`OutcomeRecorder.finish` gives the :class:`Outcome`, the
verdicts and the metrics of :data:`METRICS`, one row per episode. A single episode is the one-row
call; a recorder may be fed one instant at a time (a sweep, without storing traces) or a whole
trace at once (a log), with the same result.

The verdict of an episode is its end reason (:data:`REASONS`) when it ended early, else
``attracted`` when the largest transverse norm over the last ``judge_window_s`` of its nominal
length is at most ``converge_tol``, else ``not_converged`` (also when the controller has no
transverse coordinates: its norms are NaN).

>>> rec = OutcomeRecorder(2, converge_tol=0.05, judge_window_s=1.0, end_s=2.0,
...                       control_period=0.5)
>>> rec.record([0, 1], t=[0.0, 0.5, 1.0, 1.5], norm=[[0.3, 0.1, 0.04, 0.01], [0.3, 0.2, 0.1, 0.2]])
>>> out = rec.finish(reason=[0, 0], end_time_s=[2.0, 2.0])
>>> out.verdict.tolist(), out.time_to_converge_s.tolist()
(['attracted', 'not_converged'], [1.0, nan])
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["REASONS", "VERDICTS", "METRICS", "Outcome", "OutcomeRecorder", "reason_code"]

Array = NDArray[np.float64]

#: Reason codes (index) of an early end; 0 means the episode ran to its end.
REASONS = (None, "diverged", "slip", "lost_contact", "ball_fell")
#: Every verdict an episode can get.
VERDICTS = ("attracted", "not_converged", "diverged", "slip", "lost_contact", "ball_fell")
#: The per-episode metrics row (the campaign datasets' result columns, in this order).
METRICS = ("verdict", "transverse_norm_final", "time_to_converge_s", "Fn_min_N", "slip_max",
           "torque_peak_Nm", "end_time_s", "torque_variation_per_s")  # fmt: skip


def reason_code(reason: str | None) -> int:
    """The index in :data:`REASONS` of an end reason (None: ran to its end)."""
    return REASONS.index(reason)


@dataclasses.dataclass
class Outcome:
    """Verdicts and metrics of n episodes (arrays of length n).

    Attributes
    ----------
    verdict : (n,) str, one of :data:`VERDICTS`.
    transverse_norm_final : (n,) largest |x_perp| over the judging window (NaN if ended early).
    time_to_converge_s : (n,) time after which |x_perp| stayed at most the tolerance, to the
        end of the control period where it last exceeded it [s] (NaN unless attracted).
    Fn_min_N : (n,) smallest contact normal force after settling [N] (NaN: none measured).
    slip_max : (n,) largest slip speed after settling [m/s] (NaN: not measured).
    torque_peak_Nm : (n,) largest |torque| commanded [N m] (NaN: none).
    end_time_s : (n,) when the episode ended [s].
    torque_variation_per_s : (n,) total variation of the commanded torque over the judging
        window, sum |u_k - u_(k-1)|, per second of it [N m / s]: the chattering of the law
        (NaN if the episode ended early).
    """

    verdict: NDArray[np.str_]
    transverse_norm_final: Array
    time_to_converge_s: Array
    Fn_min_N: Array
    slip_max: Array
    torque_peak_Nm: Array
    end_time_s: Array
    torque_variation_per_s: Array

    def __len__(self) -> int:
        return int(self.verdict.size)

    @property
    def attracted(self) -> NDArray[np.bool_]:
        return self.verdict == "attracted"

    def counts(self) -> dict[str, int]:
        """Episodes per verdict (every verdict of :data:`VERDICTS`, zeros included)."""
        return {v: int(np.sum(self.verdict == v)) for v in VERDICTS}

    def columns(self) -> dict[str, NDArray[Any]]:
        """The metrics as arrays, in the order of :data:`METRICS`."""
        return {name: getattr(self, name) for name in METRICS}

    def row(self, i: int = 0) -> dict[str, Any]:
        """Episode ``i``'s metrics as Python values (NaN as None, for JSON)."""
        out: dict[str, Any] = {"verdict": str(self.verdict[i])}
        for name in METRICS[1:]:
            value = float(getattr(self, name)[i])
            out[name] = value if np.isfinite(value) else None
        return out


class OutcomeRecorder:
    """Running metrics of ``n`` episodes, fed at their control instants (see the module
    docstring).

    Parameters
    ----------
    n : int
        Episodes.
    converge_tol : float
        Transverse-norm bound of an attracted verdict.
    judge_window_s : float
        Length of the final window in which the verdict is judged [s].
    end_s : float
        The episodes' nominal end time [s]: the window is its last ``judge_window_s``.
    control_period : float
        Control period [s]: a norm read at time t holds until t + control_period.
    """

    def __init__(
        self, n: int, *, converge_tol: float, judge_window_s: float, end_s: float,
        control_period: float,
    ) -> None:  # fmt: skip
        self.converge_tol = converge_tol
        self.control_period = control_period
        # The 1e-9 s keeps an instant on the window's edge inside it despite rounding of t.
        self.judge_from = end_s - judge_window_s - 1e-9
        self.judge_window_s = judge_window_s
        self._worst = np.zeros(n)
        self._last_bad = np.zeros(n)
        self._fn_min = np.full(n, np.nan)
        self._slip_max = np.full(n, np.nan)
        self._torque_peak = np.full(n, np.nan)
        self._variation = np.zeros(n)
        self._last_torque = np.full(n, np.nan)

    def record(
        self,
        index: ArrayLike,
        t: ArrayLike,
        norm: ArrayLike,
        *,
        fn: ArrayLike | None = None,
        slip: ArrayLike | None = None,
        torque: ArrayLike | None = None,
        settled: ArrayLike = True,
    ) -> None:
        """Add the measurements of episodes ``index`` at control instants ``t``.

        Parameters
        ----------
        index : (m,) int
            Which episodes.
        t : float or (k,)
            The instants [s].
        norm : (m,) or (m, k)
            Transverse norm |x_perp| there (NaN: none).
        fn, slip, torque : (m,) or (m, k), optional
            Contact normal force [N], slip speed [m/s], commanded torque [N m]; NaN entries
            (an episode already ended) are ignored.
        settled : bool or (k,) bool
            Which instants are past the settling time: only those count for F_n and the slip.
        """
        index = np.asarray(index, dtype=np.intp)
        if np.ndim(t) == 0:  # one instant: the per-period call of a sweep, kept lean
            self._record_instant(index, float(t), norm, fn, slip, torque, bool(settled))
            return
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if not (t.size and index.size):
            return
        settled = np.broadcast_to(np.asarray(settled, dtype=bool), t.shape)

        def block(values: ArrayLike) -> Array:
            return np.asarray(values, dtype=float).reshape(index.size, t.size)

        norm = block(norm)
        bad = norm > self.converge_tol
        when = np.where(bad, t, -np.inf).max(axis=1)
        self._last_bad[index] = np.maximum(self._last_bad[index], when)
        window = t >= self.judge_from
        if window.any():  # NaN propagates: no transverse coordinates, no attraction
            self._worst[index] = np.maximum(self._worst[index], norm[:, window].max(axis=1))
        if torque is not None:
            self._add_variation(index, t, block(torque))
        for values, into, reduce, only_settled in (
            (fn, self._fn_min, np.fmin, True),
            (slip, self._slip_max, np.fmax, True),
            (None if torque is None else np.abs(block(torque)), self._torque_peak, np.fmax, False),
        ):
            if values is None:
                continue
            values = block(values)
            if only_settled:
                values = values[:, settled]
            if values.shape[1]:
                with np.errstate(invalid="ignore"):  # all-NaN rows stay NaN
                    into[index] = reduce(into[index], reduce.reduce(values, axis=1))

    def _record_instant(self, index, t, norm, fn, slip, torque, settled) -> None:
        """:meth:`record` at one instant (the same reductions, without the trace's axis)."""
        norm = np.asarray(norm, dtype=float)
        bad = index[norm > self.converge_tol]
        if bad.size:
            self._last_bad[bad] = np.maximum(self._last_bad[bad], t)
        if t >= self.judge_from:
            self._worst[index] = np.maximum(self._worst[index], norm)
        if settled and fn is not None:
            self._fn_min[index] = np.fmin(self._fn_min[index], fn)
        if settled and slip is not None:
            self._slip_max[index] = np.fmax(self._slip_max[index], slip)
        if torque is not None:
            self._torque_peak[index] = np.fmax(self._torque_peak[index], np.abs(torque))
            self._add_variation(index, np.array([t]), np.asarray(torque, float).reshape(-1, 1))

    def _add_variation(self, index: Array, t: Array, torque: Array) -> None:
        """Add |u_k - u_(k-1)| of the torques (m, k) at instants t (k,) to the window's total
        variation, for steps whose both instants lie in the judging window."""
        previous = np.concatenate([self._last_torque[index][:, None], torque[:, :-1]], axis=1)
        inside = t - self.control_period >= self.judge_from
        if inside.any():
            step = np.abs(torque[:, inside] - previous[:, inside])
            self._variation[index] += np.where(np.isfinite(step), step, 0.0).sum(axis=1)
        self._last_torque[index] = torque[:, -1]

    def finish(self, reason: ArrayLike, end_time_s: ArrayLike) -> Outcome:
        """The :class:`Outcome`, from each episode's end code (:data:`REASONS` index, 0: ran to
        its end) and end time [s]."""
        reason = np.asarray(reason, dtype=np.intp).reshape(-1)
        finished = reason == 0
        judged = np.where(self._worst <= self.converge_tol, "attracted", "not_converged")
        names = np.array(["", *REASONS[1:]], dtype=object)
        verdict = np.where(finished, judged, names[reason]).astype(str)
        attracted = verdict == "attracted"
        return Outcome(
            verdict=verdict,
            transverse_norm_final=np.where(finished, self._worst, np.nan),
            time_to_converge_s=np.where(attracted, self._last_bad + self.control_period, np.nan),
            Fn_min_N=self._fn_min.copy(),
            slip_max=self._slip_max.copy(),
            torque_peak_Nm=self._torque_peak.copy(),
            end_time_s=np.asarray(end_time_s, dtype=float).reshape(-1).copy(),
            torque_variation_per_s=np.where(
                finished, self._variation / max(self.judge_window_s, self.control_period), np.nan
            ),
        )
