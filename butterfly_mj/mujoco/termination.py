"""When an episode ends, and what its verdict is: one rule for single episodes and sweeps.

:class:`Termination` is evaluated after every physics step, on one simulation (Python floats and
``SCALAR``) or many at once (arrays and ``VECTOR``), with the same code. An episode ends, the
first matching reason in this order, when

* ``diverged`` - the state is not finite, or MuJoCo raised a warning;
* ``slip`` - the slip speed exceeds ``slip_threshold`` [m/s] (checked at control steps, where the
  state is read);
* ``lost_contact`` - no ball-plate contact for more than ``lost_contact_s``;
* ``ball_fell`` - the ball centre is below every point the plates can reach.

Contact and slip are not judged during the first ``settle_s``: a state set exactly touching gets
its contacts on the first steps. The verdict and metrics of an episode (``attracted`` or
``not_converged`` when it ran to its end, by ``converge_tol`` and ``judge_window_s``) are
:mod:`butterfly_mj.outcome`'s: :meth:`Termination.recorder`.

>>> rule = Termination.for_robot(0.25, timestep=0.001)
>>> rule.lost_contact_steps, rule.settle_steps
(20, 5)
>>> REASONS[rule.reason_code(step=10, finite=True, warned=False, slip=0.0, without=21,
...                          ball_y=0.1, xp=SCALAR)]
'lost_contact'
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace
from typing import Any

import numpy as np

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.xp import SCALAR, VECTOR
from butterfly_mj.outcome import REASONS, VERDICTS, Outcome, OutcomeRecorder

__all__ = ["Termination", "REASONS", "VERDICTS", "SCALAR", "VECTOR"]

#: Reason codes, indices into :data:`~butterfly_mj.outcome.REASONS` (0: the episode goes on).
DIVERGED, SLIP, LOST_CONTACT, BALL_FELL = 1, 2, 3, 4


@dataclasses.dataclass(frozen=True)
class Termination:
    """The end rule of an episode (see the module docstring).

    Attributes
    ----------
    fall_below : float
        World height [m] under which the ball has left the robot.
    timestep : float
        Physics time step [s].
    lost_contact_s, slip_threshold, settle_s : float
        [s], [m/s], [s].
    converge_tol : float
        Transverse-norm bound of an attracted episode.
    judge_window_s : float
        Length of the final window in which convergence is judged [s].
    """

    fall_below: float
    timestep: float
    lost_contact_s: float = 0.02
    slip_threshold: float = 0.01
    settle_s: float = 0.005
    converge_tol: float = 0.05
    judge_window_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("timestep", "lost_contact_s", "slip_threshold", "converge_tol"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise UserInputError(f"{name}: must be positive and finite, got {value!r}")
        for name in ("settle_s", "judge_window_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise UserInputError(f"{name}: must be non-negative and finite, got {value!r}")

    @classmethod
    def for_robot(cls, reach: float, *, timestep: float, **settings: float) -> Termination:
        """The rule for a robot whose ball centre stays within ``reach`` [m] of the hinge."""
        return cls(fall_below=-reach, timestep=timestep, **settings)

    @property
    def lost_contact_steps(self) -> int:
        """Physics steps without contact that end an episode (more than this many)."""
        return int(round(self.lost_contact_s / self.timestep))

    @property
    def settle_steps(self) -> int:
        return int(round(self.settle_s / self.timestep))

    def count_without_contact(self, without: Any, ncon: Any, step: int) -> Any:
        """Consecutive physics steps without a ball-plate contact, after the settling time
        (integers or integer arrays: the count grows where ``ncon`` is 0 and resets elsewhere)."""
        if np.ndim(step):  # a step per simulation (environments out of step with each other)
            return (without + 1) * (ncon == 0) * (np.asarray(step) >= self.settle_steps)
        if step < self.settle_steps:
            return 0 * without
        return (without + 1) * (ncon == 0)

    def reason_code(
        self,
        *,
        step: int,
        finite: Any,
        warned: Any,
        slip: Any,
        without: Any,
        ball_y: Any,
        xp: SimpleNamespace,
    ) -> Any:
        """Index into :data:`REASONS` (0: go on) after physics step ``step``.

        ``finite`` and ``warned`` are booleans (or boolean arrays), ``slip`` the slip speed at the
        last control step [m/s], ``without`` the count of :meth:`count_without_contact` and
        ``ball_y`` the ball centre's world height [m].
        """
        settled = step >= self.settle_steps
        w = xp.where
        return w(
            (finite == 0) | (warned != 0),
            DIVERGED,
            w(
                (slip > self.slip_threshold) & settled,
                SLIP,
                w(
                    without > self.lost_contact_steps,
                    LOST_CONTACT,
                    w(ball_y < self.fall_below, BALL_FELL, 0),
                ),
            ),
        )

    def recorder(self, n: int, *, end_s: float, control_period: float) -> OutcomeRecorder:
        """The outcome recorder of ``n`` episodes judged by this rule, of nominal length
        ``end_s`` [s], controlled every ``control_period`` [s]."""
        return OutcomeRecorder(n, converge_tol=self.converge_tol,
                               judge_window_s=self.judge_window_s, end_s=end_s,
                               control_period=control_period)  # fmt: skip

    def judge(self, t: Any, norm: Any, *, fn: Any, slip: Any, torque: Any, reason: int,
              end_s: float, control_period: float) -> Outcome:  # fmt: skip
        """The one-row :class:`~butterfly_mj.outcome.Outcome` of one episode's trace at its
        control instants ``t`` (k,) [s]: |x_perp|, F_n [N], slip [m/s] and torque [N m], each
        (k,); ended with the code ``reason`` at ``end_s`` [s] (an episode's log and the
        environments judge their traces by it)."""
        t = np.asarray(t, dtype=float)
        recorder = self.recorder(1, end_s=end_s, control_period=control_period)
        recorder.record([0], t, np.asarray(norm)[None], fn=np.asarray(fn)[None],
                        slip=np.asarray(slip)[None], torque=np.asarray(torque)[None],
                        settled=self.settled(np.round(t / self.timestep)))  # fmt: skip
        return recorder.finish([reason], [end_s])

    def settled(self, step: Any) -> Any:
        """Whether physics step ``step`` (an integer or an array) is past the settling time."""
        return step >= self.settle_steps

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)
