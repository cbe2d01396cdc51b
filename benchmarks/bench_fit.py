"""``fit`` on lab-style captures: four 30 s runs of the NTNU robot in MuJoCo (from rest and from
the orbit, two seeds of the logger's quirks each), written as terminal captures, three free
parameters (R_b, J_b, ball_damping) from a start 3 % off, one log held out whole."""

from __future__ import annotations

import importlib.util
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _test_helpers():
    """The capture writer the tests use (tests/ is not a package: loaded by its path)."""
    spec = importlib.util.spec_from_file_location(
        "test_replay", ROOT / "tests/studies/test_replay.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run() -> tuple[list[tuple[str, str]], dict]:
    from butterfly_mj.model.robots import robot_params
    from butterfly_mj.mujoco.episode import EpisodeConfig
    from butterfly_mj.planning.presets import orbit_from_preset
    from butterfly_mj.runs.episode import run_mujoco_episode
    from butterfly_mj.sensing.robot_log import LogReading, read_many
    from butterfly_mj.studies.fit import fit
    from controllers import EPISODE_Q, stabilize

    helpers = _test_helpers()
    params = robot_params("ntnu")
    orbit = orbit_from_preset(params, "ntnu")
    ctrl = stabilize(orbit, Q=EPISODE_Q).controller
    folder = Path(tempfile.mkdtemp())
    paths = []
    for k, start in enumerate(("rest", "orbit", "rest", "orbit")):
        _, log = run_mujoco_episode(params, orbit, ctrl, EpisodeConfig(duration=30.0), start=start)
        columns = helpers._ntnu_columns(params, log.t, log.state, seed=k)
        path = folder / f"run{k}.log"
        path.write_bytes(helpers._capture([helpers._record_lines(columns)]))
        paths.append(path)
    logs = read_many(paths, LogReading(format="ntnu"))
    start = params.replace(R_b=params.R_b * 1.03, J_b=params.J_b * 0.97, ball_damping=1e-8)
    begin = time.perf_counter()
    result = fit(start, logs, ["R_b", "J_b", "damping"], holdout_logs=["run3"])
    wall = time.perf_counter() - begin
    rows = [
        ("fit, 4 x 30 s captures, 3 free, run3 held out: wall time", f"{wall:.0f} s"),
        ("evaluations", str(result["evaluations"])),
        ("training windows / held-out windows",
         f"{result['windows_train']} / {result['windows_holdout']}"),
        ("R_b / J_b fitted against the truth", f"{result['fitted']['R_b'] / params.R_b - 1:+.2%}"
         f" / {result['fitted']['J_b'] / params.J_b - 1:+.2%}"),
        ("held-out median phi error at 0.5 s, before / after",
         "{before:.4f} / {after:.4f} rad".format(**result["holdout_median_rad"])),
    ]  # fmt: skip
    return rows, {"wall_s": wall, **{k: v for k, v in result.items() if k != "params"}}


if __name__ == "__main__":
    for name, value in run()[0]:
        print(f"| {name} | {value} |")
