"""Replay of robot logs built from this package's own MuJoCo runs, written with the NTNU quirks
(camera 8.5 ms old and held for 5.5 ms, 6 significant digits, repeated and out-of-order
timestamps, phi = x = y = 0 before the ball is found)."""

import json

import numpy as np
import pytest

from butterfly_mj.cli import main
from butterfly_mj.errors import UserInputError
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.robots import robot_params
from butterfly_mj.mujoco.episode import EpisodeConfig
from butterfly_mj.planning.presets import orbit_from_preset
from butterfly_mj.runs.episode import run_mujoco_episode
from butterfly_mj.sensing.robot_log import read_log, write_csv, write_ntnu
from butterfly_mj.studies.replay import replay


@pytest.fixture(scope="module")
def ntnu_run():
    """30 s of the NTNU robot on its VHC from rest, in MuJoCo: (params, t, states)."""
    from controllers import EPISODE_Q, stabilize

    params = robot_params("ntnu")
    orbit = orbit_from_preset(params, "ntnu")
    ctrl = stabilize(orbit, Q=EPISODE_Q).controller
    _, log = run_mujoco_episode(params, orbit, ctrl, EpisodeConfig(duration=30.0), start="rest")
    assert log.terminated_reason is None
    return params, log.t, log.state


def _ntnu_columns(params, t, states, *, delay=0.0085, hold=0.0055, lost_s=0.3, seed=0):
    """The robot's rows at the encoder times t: camera values delay old, held for hold."""
    theta, phi, dtheta, dphi = states.T
    exposure = np.floor((t - delay) / hold) * hold  # the frame each row still shows
    phi_cam = np.interp(exposure, t, phi)
    theta_cam = np.interp(exposure, t, theta)
    rho = np.hypot(*RimGeometry.from_params(params).evaluate(phi_cam).rho.T)
    x, y = rho * np.sin(phi_cam - theta_cam), rho * np.cos(phi_cam - theta_cam)
    lost = t < lost_s
    cols = {"t": t, "torque": np.zeros_like(t), "theta": theta, "phi": phi_cam, "dtheta": dtheta,
            "dphi": dphi, "x": x, "y": y}  # fmt: skip
    for name in ("phi", "x", "y"):
        cols[name] = np.where(lost, 0.0, cols[name])
    rng = np.random.default_rng(seed)
    order = np.arange(t.size)
    dup = rng.choice(t.size - 2, size=t.size // 50, replace=False) + 1
    order = np.sort(np.concatenate([order, dup]))  # repeated rows
    swap = rng.choice(order.size - 2, size=order.size // 100, replace=False)
    order[swap], order[swap + 1] = order[swap + 1], order[swap].copy()  # timestamps stepping back
    return {k: v[order] for k, v in cols.items()}


def test_replay_of_an_ntnu_format_log_recovers_the_robot(ntnu_run, tmp_path):
    """The issue's bar: median |phi error| <= 0.01 rad at 0.5 s with the ntnu robot; the
    constant-velocity baseline is far worse."""
    params, t, states = ntnu_run
    path = tmp_path / "run.log"
    write_ntnu(path, _ntnu_columns(params, t, states))
    log = read_log(path, "ntnu")
    assert log.camera_t[0] >= 0.3 - 0.0085 - 1e-9  # the rows before the ball was found dropped
    rate = log.describe()["camera_rate_hz"]
    assert rate == pytest.approx(1 / 0.0055, rel=0.1)
    result = replay(params, log, horizon=0.5)
    assert result["windows"] >= 100
    assert result["phi_err_median_rad"] <= 0.01
    assert result["baseline_const_velocity_median_rad"] > 5 * result["phi_err_median_rad"]
    # the wrong robot (the report's rim and ball) predicts far worse on the same log
    wrong = replay(robot_params("report"), log, horizon=0.5)
    assert wrong["phi_err_median_rad"] > 5 * result["phi_err_median_rad"]


def test_the_log_is_read_back_as_written(ntnu_run, tmp_path):
    """csv without quirks: the smoothed plate motion and ball state are MuJoCo's own."""
    params, t, states = ntnu_run
    path = tmp_path / "run.csv"
    write_csv(path, {"t": t, "theta": states[:, 0], "phi": states[:, 1]})
    log = read_log(path, "csv")
    mid = (t > 2) & (t < 28)
    th, dth, _ = log.plate_motion(t[mid])
    phi, dphi = log.ball(t[mid])
    assert np.max(np.abs(th - states[mid, 0])) < 1e-4
    assert np.median(np.abs(dth - states[mid, 2])) < 0.01
    assert np.max(np.abs(phi - states[mid, 1])) < 1e-4
    assert np.median(np.abs(dphi - states[mid, 3])) < 0.01


def test_replay_on_the_command_line(ntnu_run, tmp_path):
    params, t, states = ntnu_run
    path = tmp_path / "run.log"
    write_ntnu(path, _ntnu_columns(params, t, states))
    out = tmp_path / "r.json"
    argv = ["replay", str(path), "--format", "ntnu", "--robot", "ntnu", "--json", str(out)]
    assert main([*argv, "--plot", str(tmp_path)]) == 0
    data = json.loads(out.read_text())
    keys = ("windows", "horizon_s", "engine", "phi_err_median_rad", "phi_err_p90_rad",
            "baseline_const_velocity_median_rad")  # fmt: skip
    assert all(k in data for k in keys) and data["engine"] == "analytic"
    assert (tmp_path / "replay_error.png").exists() and (tmp_path / "replay_trace.png").exists()
    assert main(["replay", str(path), "--format", "csv"]) == 2  # not a csv: refused, named


def test_bad_logs_are_refused_with_a_message_naming_the_problem(tmp_path):
    empty = tmp_path / "e.log"
    empty.write_text("nothing here\n")
    with pytest.raises(UserInputError, match=r"\[inf\]"):
        read_log(empty, "ntnu")
    bad = tmp_path / "b.csv"
    bad.write_text("t,angle\n0,1\n")
    with pytest.raises(UserInputError, match="theta"):
        read_log(bad, "csv")
    with pytest.raises(UserInputError, match="no such file"):
        read_log(tmp_path / "missing.csv")
    with pytest.raises(UserInputError, match="--format"):
        read_log(bad, "excel")


@pytest.mark.slow
def test_fit_recovers_the_ball_from_a_log(ntnu_run, tmp_path):
    """Starting 3 % off in R_b and 15 % off in J_b, the fit over replay windows finds the robot
    that made the log (measured: R_b -0.1 %, J_b -0.7 %) and the held-out error falls to the
    level of the true parameters."""
    from butterfly_mj.model.params import load_params
    from butterfly_mj.studies.fit import fit_report

    params, t, states = ntnu_run
    path = tmp_path / "run.log"
    first = t < 16.0  # 16 s of the run: enough windows, half the fit's time
    write_ntnu(path, _ntnu_columns(params, t[first], states[first]))
    log = read_log(path, "ntnu")
    start = params.replace(R_b=params.R_b * 1.03, J_b=params.J_b * 0.85)
    report = fit_report(start, [log], ["R_b", "J_b"])
    result = report.summary
    assert result["fitted"]["R_b"] == pytest.approx(params.R_b, rel=0.005)
    assert result["fitted"]["J_b"] == pytest.approx(params.J_b, rel=0.03)
    truth = replay(params, log, horizon=0.5)["phi_err_median_rad"]
    assert result["holdout_median_rad"]["before"] > 10 * result["holdout_median_rad"]["after"]
    assert result["holdout_median_rad"]["after"] < 2 * truth
    report.publish(log_stem=tmp_path / "fitted", quiet=True)
    fitted = load_params(tmp_path / "fitted.toml")
    assert (fitted.R_b, fitted.J_b) == (result["fitted"]["R_b"], result["fitted"]["J_b"])
    assert fitted.rim == params.rim and fitted.m == params.m


def test_fit_on_the_command_line_recovers_the_dissipation_of_a_fixed_plate_log(tmp_path):
    """The lab's fixed-plate experiment, made in MuJoCo: the ball rocks on the held plates of the
    NTNU robot losing about a quarter of its swing energy per swing. `fit --free damping,rolling`
    from a conservative start finds both coefficients and writes them as --params TOML."""
    from butterfly_mj.model.params import load_params
    from butterfly_mj.mujoco.drive import run_driven
    from butterfly_mj.mujoco.runtime import ButterflyMujoco

    truth = robot_params("ntnu").replace(ball_damping=2e-7, rolling_resistance=5e-5)
    run = run_driven(ButterflyMujoco.from_params(truth), lambda t: (np.zeros_like(t),) * 3,
                     [0.0, 0.6, 0.0, 0.0], 4.0)  # fmt: skip
    n = len(run["state"])
    path = tmp_path / "fixed.csv"
    write_csv(path, {"t": run["t"][:n], "theta": run["state"][:, 0], "phi": run["state"][:, 1]})
    out, stem = tmp_path / "fit.json", tmp_path / "fitted"
    argv = ["fit", str(path), "--robot", "ntnu", "--free", "damping,rolling"]
    assert main([*argv, "--json", str(out), "--log", str(stem)]) == 0
    data = json.loads(out.read_text())
    assert data["fitted"]["ball_damping"] == pytest.approx(2e-7, rel=0.02)
    assert data["fitted"]["rolling_resistance"] == pytest.approx(5e-5, rel=0.02)
    held = data["holdout_median_rad"]
    assert held["after"] < held["before"] / 100
    fitted = load_params(stem.with_suffix(".toml"))
    assert fitted.ball_damping == data["fitted"]["ball_damping"] and fitted.rim == truth.rim
    # names the fit does not know are refused on the command line
    assert main(["fit", str(path), "--free", "dampign"]) == 2


def test_the_free_names_expand_aliases():
    from butterfly_mj.studies.fit import expand_free

    ntnu = robot_params("ntnu")
    assert expand_free(ntnu, ["rim", "damping", "rim_c0"]) == [
        "rim_c0", "rim_cos2", "rim_cos4", "rim_cos6", "rim_cos8", "ball_damping"
    ]  # fmt: skip
    with pytest.raises(UserInputError, match="'spin' is not a parameter"):
        expand_free(ntnu, ["spin"])
