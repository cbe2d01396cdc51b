"""MuJoCo step throughput of the validated model (one thread, dt = 1 ms, implicitfast)."""

from __future__ import annotations

from butterfly_mj.model.params import RobotParams
from butterfly_mj.studies.validate_mujoco import step_rate


def run() -> list[tuple[str, str]]:
    rate = step_rate(RobotParams(), steps=50_000)
    return [
        (
            "bare mj_step, ball rolling on the tangent boxes (50k steps)",
            f"{rate['steps_per_second']:,.0f} steps/s",
        ),
        (
            "mj_step + tangent-box update (Python) before every step",
            f"{rate['steps_per_second_with_box_update']:,.0f} steps/s",
        ),
    ]
