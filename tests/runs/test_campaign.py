"""Campaigns: the spec, seeds and chunks; a row re-run alone; the engines' datasets equal;
SIGTERM and --resume give the uninterrupted dataset; report and compare on the command line."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from butterfly_mj.cli import main
from butterfly_mj.errors import UserInputError
from butterfly_mj.runs.campaign import Chunk, shipped_spec, spec_from_text
from butterfly_mj.runs.campaign_run import read_dataset, run_campaign, run_chunk
from butterfly_mj.studies.roa import report_grid

SMALL = """
[campaign]
name = "small"
seed = 11
chunk_size = 2

[base]
vhc = "designed"
duration = 0.4
judge_window_s = 0.2

[[axes]]
kind = "grid"
"scale.m" = [0.9, 1.1]

[[axes]]
kind = "random"
n = 3
orbit_phi = [0.0, 6.283185307179586]
"noise.phi" = [0.0, 0.003]
torque_limit = [0.005, 0.05]
"""


@pytest.fixture(scope="module")
def small():
    return spec_from_text(SMALL, "small")


@pytest.fixture(scope="module")
def controller(small):
    from butterfly_mj.planning.presets import orbit_from_preset
    from controllers import EPISODE_Q, stabilize

    return stabilize(orbit_from_preset(small.nominal(), "designed"), Q=EPISODE_Q).controller


def _equal(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a
    )


def test_the_spec_is_the_product_of_its_axes_with_one_seed_per_episode(small):
    assert small.size == 6
    np.testing.assert_array_equal(small.rows["scale.m"], [0.9, 0.9, 0.9, 1.1, 1.1, 1.1])
    # the random axis' rows repeat under each grid value, drawn from the spec's seed
    np.testing.assert_array_equal(small.rows["orbit_phi"][:3], small.rows["orbit_phi"][3:])
    again = spec_from_text(SMALL, "again")
    assert all(np.array_equal(small.rows[k], again.rows[k]) for k in small.rows)
    seeds = small.seeds()
    assert len(set(seeds.tolist())) == 6 and np.array_equal(small.seeds([4]), seeds[[4]])
    chunks = small.chunks()  # one plant per chunk, chunk_size 2
    assert [c.index.tolist() for c in chunks] == [[0, 1], [2], [3, 4], [5]]
    assert small.plant(4).m == pytest.approx(1.1 * small.nominal().m)


def test_the_shipped_specs(small):
    roa = shipped_spec("roa-report")
    states = roa.start_states(None, range(roa.size))
    np.testing.assert_array_equal(states, report_grid(11))  # the `roa` command's grid, in order
    robustness = shipped_spec("robustness")
    assert robustness.size >= 20_000 and len({c.number for c in robustness.chunks()}) >= 25
    disturbances, camera = shipped_spec("disturbances"), shipped_spec("camera")
    assert {"actuation.delay", "actuation.quantum", "impulse.ball", "impulse.plates"} <= set(
        disturbances.rows
    )
    assert disturbances.sensing == "state" and camera.sensing == "camera-model"
    assert camera.camera_model(0, 0).rate_hz == 30.0 and camera.config().duration >= 10


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[[axes]]\nkind = 'grid'\nspin = [1.0]", "unknown column 'spin'"),
        ("[[axes]]\nkind = 'random'\nphi0 = [0.0, 1.0]", "needs n"),
        ("[[axes]]\nkind = 'grid'\nphi0 = []", "a list of finite numbers"),
        ("[[axes]]\nkind = 'sobol'\nphi0 = [0.0]", "'grid' or 'random'"),
        ("[base]\nduration = -1.0", "duration"),
        ("[base]\nspeed = 1.0", "unknown keys ['speed']"),
        ("[campaign]\nchunk_size = 0", "chunk_size"),
        ("[results]\n", "unknown tables"),
        ("axes = [1]", "the axes are [[axes]] tables"),
        ("[[axes]]\nkind = 'grid'\n'scale.m' = [-1.0]", None),  # refused when the plant is made
        ("[[axes]]\nkind = 'grid'\n'impulse.ball' = [1e-4]", "need impulse.time"),
        ("[[axes]]\nkind = 'grid'\n'impulse.time' = [0.5]", "without impulse.ball"),
        (
            "[base]\nduration = 2.0\n[[axes]]\nkind = 'grid'\n'actuation.delay' = [3.0]",
            r"actuation.delay must lie in \[0, 2\]",
        ),
        ("[[axes]]\nkind = 'grid'\n'actuation.quantum' = [-1e-3]", "actuation.quantum"),
        (
            "[[axes]]\nkind = 'grid'\n'camera.rate_hz' = [60.0]\n'noise.phi' = [0.01]",
            "does not take noise.phi",
        ),
        ("[[axes]]\nkind = 'grid'\n'camera.dropout' = [0.95]", "dropout"),
        ("[base]\nsensor = 'lidar'", "'state' or 'camera-model'"),
        ("[base]\ncamera = {fps = 60}", r"\[base\].camera"),
    ],
)
def test_bad_specs_are_refused_naming_the_problem(text, message):
    if message is None:
        with pytest.raises(UserInputError, match="episode 0: the plant is not a robot"):
            spec_from_text(text, "bad").plant(0)
        return
    if "\\" not in message:
        message = message.replace("[", r"\[").replace("]", r"\]")
    with pytest.raises(UserInputError, match=message):
        spec_from_text(text, "bad")


def test_an_episode_rerun_alone_reproduces_its_row(small, controller):
    """Noise, torque limit and verdict of an episode depend on nothing but the episode."""
    together = run_chunk(small, small.chunks()[2], controller)  # episodes 3 and 4
    alone = run_chunk(small, Chunk(9, np.array([4])), controller)
    for name, values in alone.items():
        if name != "chunk":
            np.testing.assert_array_equal(values, together[name][1:], err_msg=name)


def test_workers_and_a_dask_cluster_give_the_same_dataset(small, controller, tmp_path):
    from distributed import LocalCluster

    run_campaign(small, controller, tmp_path / "one", workers=1)
    run_campaign(small, controller, tmp_path / "two", workers=2)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False) as cluster:
        run_campaign(small, controller, tmp_path / "dask", engine="dask",
                     scheduler=cluster.scheduler_address)  # fmt: skip
    manifest, one = read_dataset(tmp_path / "one")
    assert manifest["episodes"] == 6 and set(one["verdict"]) <= {
        "attracted",
        "not_converged",
        "slip",
        "lost_contact",
    }
    assert _equal(one, read_dataset(tmp_path / "two")[1])
    assert _equal(one, read_dataset(tmp_path / "dask")[1])
    import pandas as pd

    frame = pd.read_parquet(tmp_path / "one")
    assert len(frame) == 6 and "transverse_norm_final" in frame.columns
    with pytest.raises(UserInputError, match="holds a campaign already"):
        run_campaign(small, controller, tmp_path / "one")


def test_sigterm_then_resume_gives_the_uninterrupted_dataset(small, controller, tmp_path):
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL)
    whole, part = tmp_path / "whole", tmp_path / "part"
    run_campaign(small, controller, whole, workers=1)
    argv = [sys.executable, "-m", "butterfly_mj.cli", "campaign", "run", str(spec), "--out",
            str(part), "--workers", "1", "--no-progress"]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not list(part.glob("chunk-*.parquet")) and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(60) == 143, proc.stderr.read().decode()
    finished = len(list(part.glob("chunk-*.parquet")))
    assert 1 <= finished < 4 and not list(part.glob(".chunk*"))  # no partial files left
    with pytest.raises(UserInputError, match="chunks finished"):
        read_dataset(part)
    assert main(["campaign", "run", str(spec), "--out", str(part), "--resume", "--no-progress",
                 "--json", str(tmp_path / "run.json")]) == 0  # fmt: skip
    skipped = json.loads((tmp_path / "run.json").read_text())["chunks_skipped"]
    assert skipped == finished
    assert _equal(read_dataset(whole)[1], read_dataset(part)[1])
    os.remove(part / "_manifest.json")  # not a campaign folder any more, and not empty
    assert main(["campaign", "run", str(spec), "--out", str(part), "--no-progress"]) == 2


def test_report_and_compare_on_the_command_line(small, controller, tmp_path):
    out = tmp_path / "c"
    run_campaign(small, controller, out, workers=1)
    report = tmp_path / "r.json"
    argv = ["campaign", "report", str(out), "--json", str(report), "--plot", str(tmp_path)]
    assert main(argv) == 0
    data = json.loads(report.read_text())
    assert data["episodes"] == 6 and sum(data["verdicts"].values()) == 6
    survival = data["survival"]["scale.m"]
    assert [row["value"] for row in survival] == [0.9, 1.1] and sum(r["n"] for r in survival) == 6
    assert {row.keys() >= {"low", "high"} for row in data["survival"]["orbit_phi"]} == {True}
    assert (tmp_path / "campaign_survival.png").exists()
    compare = tmp_path / "cmp.json"
    assert main(["campaign", "compare", str(out), str(out), "--json", str(compare)]) == 0
    assert json.loads(compare.read_text())["verdict_agreement"] == 1.0
    assert main(["campaign", "report", str(tmp_path / "nothing")]) == 2
    assert main(["campaign", "run", str(tmp_path / "missing.toml")]) == 2


def test_the_analytic_unilateral_loop_runs_the_same_spec(controller, tmp_path):
    """Started on the orbit, the ball stays on the rims of the analytic unilateral loop as in
    MuJoCo, and compare reports their agreement (here complete)."""
    text = (
        SMALL.split("[[axes]]")[0]
        + """
[[axes]]
kind = "grid"
orbit_phi = [0.0, 1.5, 3.0]
"""
    )
    spec = spec_from_text(text, "analytic")
    mujoco_dir, analytic_dir = tmp_path / "m", tmp_path / "a"
    run_campaign(spec, controller, mujoco_dir, workers=1)
    run_campaign(spec, controller, analytic_dir, workers=1, model="analytic")
    _, a = read_dataset(analytic_dir)
    assert set(a["verdict"]) <= {"attracted", "not_converged"} and np.all(a["Fn_min_N"] > 0)
    out = tmp_path / "cmp.json"
    assert (
        main(["campaign", "compare", str(mujoco_dir), str(analytic_dir), "--json", str(out)]) == 0
    )
    assert json.loads(out.read_text())["attracted_agreement"] == 1.0
    with pytest.raises(UserInputError, match="noise.phi, torque_limit are MuJoCo's only"):
        run_campaign(spec_from_text(SMALL, "noisy"), controller, tmp_path / "x", model="analytic")
    for text, named in ((PUSHED, "actuation.delay"), (CAMERA, "the camera model")):
        with pytest.raises(UserInputError, match=named):
            run_campaign(spec_from_text(text, "t"), controller, tmp_path / "y", model="analytic")
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()  # refused first


PUSHED = """
[campaign]
name = "pushed"
seed = 5
chunk_size = 3

[base]
vhc = "designed"
duration = 1.0
judge_window_s = 0.3

[[axes]]
kind = "random"
n = 4
orbit_phi = [0.0, 6.283185307179586]
"actuation.delay" = [0.0, 0.004]
"actuation.quantum" = [0.0, 2e-4]
"impulse.ball" = [0.0, 5e-5]
"impulse.ball_angle" = [0.0, 6.283185307179586]
"impulse.plates" = [0.0, 2e-4]
"impulse.time" = [0.1, 0.5]
"""

CAMERA = """
[campaign]
name = "camera"
seed = 7
chunk_size = 2

[base]
vhc = "designed"
duration = 1.5
judge_window_s = 0.3
converge_tol = 0.1
camera = {rate_hz = 100.0, delay_s = 0.005}

[[axes]]
kind = "grid"
"camera.noise_rad" = [0.0, 0.002]
"camera.dropout" = [0.0, 0.5]
"""


def test_actuation_and_impulse_rows_rerun_alone_reproduce(controller):
    spec = spec_from_text(PUSHED, "pushed")
    together = run_chunk(spec, spec.chunks()[0], controller)  # episodes 0, 1, 2
    alone = run_chunk(spec, Chunk(7, np.array([2])), controller)
    for name, values in alone.items():
        if name != "chunk":
            np.testing.assert_array_equal(values, together[name][2:], err_msg=name)
    assert set(together["verdict"]) <= {"attracted", "not_converged", "slip", "lost_contact"}


def test_the_camera_model_episodes_run_one_at_a_time_and_reproduce(controller):
    """Each episode has its own estimator and camera draws from its seed: alone or with others
    the same row; a perfect camera at 100 Hz keeps the ball near the orbit."""
    spec = spec_from_text(CAMERA, "camera")
    assert spec.sensing == "camera-model" and spec.size == 4
    first = run_chunk(spec, spec.chunks()[0], controller)  # noise 0, dropout 0 and 0.5
    alone = run_chunk(spec, Chunk(5, np.array([1])), controller)
    for name, values in alone.items():
        if name != "chunk":
            np.testing.assert_array_equal(values, first[name][1:], err_msg=name)
    assert first["verdict"][0] == "attracted" and first["Fn_min_N"][0] > 0
    assert spec.camera_model(3, 1).dropout == 0.5 and spec.camera_model(3, 1).rate_hz == 100.0


def test_roa_runs_the_roa_report_campaign_with_the_decisions_of_one_batch(
    params, controller, mj_model
):
    """`butterfly-mj roa`'s path (the roa-report spec in chunks on worker processes) decides
    every start of a small grid as one in-process batched sweep does."""
    from butterfly_mj.mujoco.episode import EpisodeConfig
    from butterfly_mj.studies.roa import campaign_sweep, roa_spec, sweep

    config = EpisodeConfig(duration=2.0, judge_window_s=0.5)
    np.testing.assert_array_equal(roa_spec(3, config).start_states(None, range(135)),
                                  report_grid(3))  # fmt: skip
    reported: list[int] = []
    chunked = campaign_sweep(params, mj_model, controller, 3, config, workers=2,
                             progress=reported.append)  # fmt: skip
    whole = sweep(params, mj_model, controller, report_grid(3), config=config)
    # the workers' progress reaches the parent and sums to the nominal episode-steps
    assert len(reported) > 2 and sum(reported) == 135 * round(2.0 / mj_model.opt.timestep)
    np.testing.assert_array_equal(chunked.sweep.verdict, whole.sweep.verdict)
    np.testing.assert_allclose(chunked.transverse_norm_final, whole.transverse_norm_final,
                               rtol=1e-9, equal_nan=True)  # fmt: skip
    assert chunked.sweep.physics_steps == whole.sweep.physics_steps


def test_a_spec_under_another_controller_keeps_its_episodes():
    from butterfly_mj.runs.campaign import load_spec

    base = shipped_spec("robustness")
    smc = load_spec("robustness", controller="smc")
    assert smc.name == "robustness-smc" and smc.controller_kind == "smc"
    assert smc.digest != base.digest
    assert list(smc.rows) == list(base.rows)
    for name in base.rows:
        np.testing.assert_array_equal(smc.rows[name], base.rows[name])
    np.testing.assert_array_equal(smc.seeds(), base.seeds())
    twice = load_spec("balance-roa", controller="smc-twisting")  # replaces, not adds
    assert twice.text.count("controller =") == 1 and twice.controller_kind == "smc-twisting"
    with pytest.raises(UserInputError, match="--controller"):
        load_spec("quick", controller="pid")


def test_versus_compares_controllers_on_the_same_episodes(small, controller, tmp_path, capsys):
    """The LQR against no torque on the same episodes: the passive robot's torque (peak and
    variation) is exactly zero and it survives no more often; other episodes are refused."""
    from butterfly_mj.runs.campaign import with_controller
    from butterfly_mj.runs.campaign_report import versus_report
    from controllers.orbital import Passive

    run_campaign(small, controller, tmp_path / "lqr", workers=1)
    passive = spec_from_text(with_controller(SMALL, "none"), "small-none")
    run_campaign(passive, Passive(controller), tmp_path / "none", workers=1)
    report = versus_report([tmp_path / "lqr", tmp_path / "none"])
    s = report.summary
    assert s["controllers"] == ["lqr", "none"] and s["episodes"] == small.size
    assert s["overall"]["none"]["torque_peak_Nm"] == 0.0
    assert s["overall"]["lqr"]["torque_peak_Nm"] > 0.0
    for rows in s["by_axis"].values():
        assert sum(r["lqr"]["n"] for r in rows) == small.size
        for r in rows:
            assert r["none"]["attracted_fraction"] <= r["lqr"]["attracted_fraction"]
    assert set(report.figures) == {"versus_scale_m.png", "versus_orbit_phi.png",
                                   "versus_noise_phi.png", "versus_torque_limit.png"}  # fmt: skip
    with pytest.raises(UserInputError, match="one controller"):
        versus_report([tmp_path / "lqr", tmp_path / "lqr"])
    other = spec_from_text(SMALL.replace("seed = 11", "seed = 12"), "other")
    run_campaign(other, controller, tmp_path / "other", workers=1)
    passive_other = tmp_path / "none-other"
    run_campaign(spec_from_text(with_controller(other.text, "none"), "o"), Passive(controller),
                 passive_other, workers=1)  # fmt: skip
    with pytest.raises(UserInputError, match="other episodes"):
        versus_report([tmp_path / "lqr", passive_other])
    assert main(["campaign", "versus", str(tmp_path / "lqr"), "--no-progress"]) == 2
    assert "two or more" in capsys.readouterr().err
