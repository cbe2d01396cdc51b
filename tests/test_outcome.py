"""The one outcome: the recorder fed instant by instant (a sweep) equals the recorder fed the
whole trace (a log), and the verdict follows its stated rule."""

import numpy as np
import pytest

from butterfly_mj.outcome import METRICS, REASONS, OutcomeRecorder, reason_code


def _recorder(n):
    return OutcomeRecorder(n, converge_tol=0.05, judge_window_s=1.0, end_s=5.0,
                           control_period=0.1)  # fmt: skip


def test_instant_by_instant_equals_the_whole_trace():
    rng = np.random.default_rng(0)
    n, k = 7, 50
    t = np.arange(k) * 0.1
    norm, fn = rng.random((n, k)) * 0.1, rng.normal(size=(n, k))
    slip, torque = rng.random((n, k)), rng.normal(size=(n, k))
    for a in (norm, fn, slip, torque):
        a[2, 30:] = np.nan  # episode 2 ends at instant 30: NaN after, in a trace
    settled = np.arange(k) >= 3
    reason, end = np.zeros(n, dtype=int), np.full(n, 5.0)
    reason[2], end[2] = reason_code("lost_contact"), 3.0
    whole, steps = _recorder(n), _recorder(n)
    whole.record(np.arange(n), t, norm, fn=fn, slip=slip, torque=torque, settled=settled)
    for j in range(k):
        live = np.arange(n) if j < 30 else np.delete(np.arange(n), 2)
        steps.record(live, t[j], norm[live, j], fn=fn[live, j], slip=slip[live, j],
                     torque=torque[live, j], settled=settled[j])  # fmt: skip
    a, b = whole.finish(reason, end), steps.finish(reason, end)
    for name in METRICS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.verdict[2] == "lost_contact" and np.isnan(a.transverse_norm_final[2])
    assert a.Fn_min_N[0] == np.min(fn[0, 3:])  # settled instants only
    assert a.torque_peak_Nm[0] == np.max(np.abs(torque[0]))  # every instant


@pytest.mark.parametrize(
    ("norms", "reason", "verdict"),
    [
        ([0.3, 0.04, 0.01], None, "attracted"),  # large early, small over the last second
        ([0.01, 0.01, 0.06], None, "not_converged"),  # over the bound inside the window
        ([np.nan] * 3, None, "not_converged"),  # no transverse coordinates
        ([0.01] * 3, "slip", "slip"),  # an early end is its reason
    ],
)
def test_the_verdict_rule(norms, reason, verdict):
    rec = OutcomeRecorder(1, converge_tol=0.05, judge_window_s=1.0, end_s=2.0,
                          control_period=0.5)  # fmt: skip
    rec.record([0], [0.0, 1.0, 1.5], [norms])
    out = rec.finish([reason_code(reason)], [2.0])
    assert out.verdict.tolist() == [verdict]
    assert set(out.counts()) >= set(r for r in REASONS if r)
    if verdict == "attracted":
        assert out.time_to_converge_s[0] == pytest.approx(0.5)  # last bad at 0, + one period


def test_the_torque_variation_counts_the_judging_window_only():
    """A torque alternating +-a every period inside the final 1 s window (and anything before
    it) has total variation 2a per period there: 2a / h per second; a constant one has 0."""
    t = np.arange(50) * 0.1  # end 5 s, window [4, 5): instants 4.0 ... 4.9
    a = 0.3
    wild = np.where(np.arange(50) % 2 == 0, a, -a)
    wild[:40] = np.random.default_rng(1).normal(size=40)  # before the window: not counted
    torque = np.stack([wild, np.full(50, 0.7)])
    recorder = _recorder(2)
    recorder.record([0, 1], t, np.zeros((2, 50)), torque=torque)
    out = recorder.finish([0, 0], [5.0, 5.0])
    # steps 4.0->4.1 ... 4.8->4.9 lie in the window: 9 steps of 2a, over its 1 s
    assert out.torque_variation_per_s[0] == pytest.approx(9 * 2 * a)
    assert out.torque_variation_per_s[1] == 0.0
    early = _recorder(1)
    early.record([0], t[:10], np.zeros((1, 10)), torque=torque[:1, :10])
    assert np.isnan(early.finish([reason_code("slip")], [1.0]).torque_variation_per_s[0])
