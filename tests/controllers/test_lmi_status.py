"""An inexact LMI solution ("AlmostSolved") stands only on the Floquet check of its gains."""

import dataclasses

import numpy as np
import pytest

import controllers.synthesis as synthesis
from controllers.riccati_reference import solve_periodic_riccati


def _fake_lmi(sign: float):
    """solve_lmi returning the reference solution times ``sign``, marked inexact."""

    def fake(t, A, B, Q, gamma, period, **_):
        ref = solve_periodic_riccati(t, A, B, Q, gamma, period)
        grid = np.append(ref.t, period)
        X = np.concatenate([ref.X, ref.X[:1]])

        @dataclasses.dataclass
        class Result:
            status: str = "AlmostSolved"
            solver_time_s: float = 0.0

            def X(self, tt):  # noqa: N802 (the solution's name)
                i = np.clip(np.searchsorted(grid, tt), 0, len(grid) - 1)
                return sign * X[i]

        return Result()

    return fake


def test_an_inexact_lmi_with_destabilising_gains_is_refused(monkeypatch, designed):
    monkeypatch.setattr(synthesis, "solve_lmi", _fake_lmi(-1.0))  # K of the wrong sign
    with pytest.raises(synthesis.StabilizationError, match="do not stabilise"):
        synthesis.stabilize(designed, solver="lmi")


def test_an_inexact_lmi_with_stabilising_gains_is_accepted_and_says_why(monkeypatch, designed):
    monkeypatch.setattr(synthesis, "solve_lmi", _fake_lmi(1.0))
    result = synthesis.stabilize(designed, solver="lmi")
    assert result.floquet.stable
    assert result.extra["lmi_status"] == "AlmostSolved"
    assert "Floquet check" in result.extra["lmi_accepted_by"]
