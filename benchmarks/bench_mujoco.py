"""MuJoCo step throughput of the validated model on one thread, in contact."""

from __future__ import annotations

from butterfly_mj.model.params import RobotParams
from butterfly_mj.studies.validate_mujoco import step_rate


def run() -> list[tuple[str, str]]:
    rate = step_rate(RobotParams(), steps=40_000)
    return [
        (
            "bare mj_step, ball rocking in contact on locked plates from phi 0.25 (40k steps,"
            " timed per call)",
            f"{1e6 / rate['steps_per_second']:.2f} µs/step ({rate['steps_per_second']:,.0f}"
            f" steps/s); {rate['contact_fraction']:.1%} of the steps in contact",
        ),
        (
            "mj_step + the public update_contact_geometry() before every step (Python)",
            f"{1e6 / rate['steps_per_second_with_box_update']:.2f} µs/step",
        ),
    ]
