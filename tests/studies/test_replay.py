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
from butterfly_mj.sensing.robot_log import read_log, read_logs, write_csv, write_ntnu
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
    figures = tmp_path / "figures"
    assert main([*argv, "--json", str(out), "--log", str(stem), "--plot", str(figures)]) == 0
    assert [p.name for p in figures.iterdir()] == ["fit_error.png"]  # --plot acts
    data = json.loads(out.read_text())
    assert data["fitted"]["ball_damping"] == pytest.approx(2e-7, rel=0.02)
    assert data["fitted"]["rolling_resistance"] == pytest.approx(5e-5, rel=0.02)
    held = data["holdout_median_rad"]
    assert held["after"] < held["before"] / 100
    # verify fixed-plates with the fitted values swings as the log did
    (rocking,) = data["free_oscillation"]
    assert rocking["period_s"]["fitted_model"] == pytest.approx(
        rocking["period_s"]["log"], rel=0.01
    )
    loss = rocking["energy_loss_per_swing"]
    assert loss["log"] > 0.1  # it really loses energy
    assert loss["fitted_model"] == pytest.approx(loss["log"], abs=0.02)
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


def _record_lines(columns):
    """The records write_ntnu writes for ``columns``, one per row (no line ends)."""
    names = [n for n in ("t", "torque", "theta", "phi", "dtheta", "dphi", "x", "y") if n in columns]
    data = np.column_stack([np.asarray(columns[n], float) for n in names])
    return ["[inf] " + ",".join(f"{n}={v:.6g}" for n, v in zip(names, row, strict=True))
            for row in data]  # fmt: skip


_PROMPT = ("\x1b]0;robot@lab: ~/butterfly\x07\x1b[01;32mrobot@lab\x1b[00m:\x1b[01;34m~/butterfly"
           "\x1b[00m$ ")  # fmt: skip


def _capture(runs, *, observer=True, done=False, estimates=None) -> bytes:
    """A terminal recording of the lab's program with every quirk the issue lists, around the
    records of each run in ``runs`` (lists of record lines): a non-UTF-8 date, prompts with
    escapes, backspaced typing and a failed command, build output, status lines, observer
    estimates each followed by a lone number (``estimates``: per run, the (n, 4) states they
    print, one per record; else constants), ^C before a record, a record cut after a comma in
    the middle and one cut mid-number at the end, CR LF everywhere."""
    out = [b"Script started on l\xf8r 19 des 2026 14:02:11 CET\r\n"]
    text = [
        _PROMPT + "./x.sh\r\n", "bash: ./x.sh: No such file or directory\r\n",
        _PROMPT + "cmake .. && make && ./rn\b\bun\x1b[K\r\n",
        "-- Configuring done\r\n", "-- Build files have been written to: /home/robot/build\r\n",
        "[ 50%] Built target butterfly\r\n", "[100%] Built target run\r\n",
    ]  # fmt: skip
    for r, records in enumerate(runs):
        text += ["[inf] initializing hardware..\r\n", "[inf] done\r\n", "[inf] 0 0 0\r\n",
                 "[inf] 0.0132 -0.0021 0.4\r\n",
                 "[inf] Eps measured 0.01 0.02 0.03\r\n"]  # fmt: skip
        for i, line in enumerate(records):
            if i == len(records) // 2:
                text.append(line.split(",theta=")[0] + ",\r\n")  # an extra record cut short
            text.append(("^C" if i == len(records) // 3 else "") + line + "\r\n")
            if observer and i % 7 == 3:
                q = (0.1, 2.5, 0.01, 1.9) if estimates is None else estimates[r][i]
                text += ["[obs] q1 : {:.6g} q2: {:.6g} dq1: {:.6g} dq2: {:.6g}\r\n".format(*q),
                         "0.0417\r\n"]  # fmt: skip
        text += ["[inf] ball was lost\r\n", "[inf] stopped\r\n", "\x1b[A\x1b[C" + _PROMPT + "\r\n"]
        if r == len(runs) - 1:
            text.append("Script done on l\xf8r 19 des\r\n" if done else "")
            text.append(records[-1].split(",theta=")[0] + ",theta=26")  # cut at the very end
    return out[0] + "".join(text).encode("latin-1")


def test_a_terminal_capture_replays_as_its_clean_log(ntnu_run, tmp_path):
    """The lab's files as `script` records them: every quirk skipped and counted, and the
    replay equals the clean log's exactly."""
    params, t, states = ntnu_run
    columns = _ntnu_columns(params, t, states)
    clean, capture = tmp_path / "clean.log", tmp_path / "capture.log"
    write_ntnu(clean, columns)
    records = _record_lines(columns)
    truth = np.column_stack([np.interp(columns["t"], t, states[:, j]) for j in range(4)])
    capture.write_bytes(_capture([records], estimates=[truth]))
    a, b = read_log(clean, "ntnu"), read_log(capture, "ntnu")
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.phi, b.phi)
    observed = len(range(3, len(records), 7))  # an estimate after every 7th record from the 4th
    assert b.capture["skipped_lines"] == {"script": 1, "prompt": 4, "build": 4, "status": 7,
                                          "observer": 2 * observed, "truncated": 2}  # fmt: skip
    assert b.capture["segments"] == 1 and b.capture["observer"].shape == (observed, 5)
    ra, rb = replay(params, a, horizon=0.5), replay(params, b, horizon=0.5)
    # the observer channel, here MuJoCo's true state: the windows' start estimates against it
    assert ra["observer"] is None and rb["observer"]["windows"] == rb["windows"]
    assert rb["observer"]["phi_median_abs_diff_rad"] < 2e-3
    assert rb["observer"]["dphi_median_abs_diff_rad_s"] < 0.05
    for key in ("windows", "phi_err_median_rad", "phi_err_p90_rad",
                "baseline_const_velocity_median_rad"):  # fmt: skip
        assert ra[key] == rb[key], key


def test_strict_refuses_the_first_foreign_line_naming_it(ntnu_run, tmp_path, capsys):
    params, t, states = ntnu_run
    capture = tmp_path / "capture.log"
    capture.write_bytes(_capture([_record_lines(_ntnu_columns(params, t[:400], states[:400]))]))
    with pytest.raises(UserInputError, match=r"line 1 is not a record \(--strict\): 'Script"):
        read_log(capture, "ntnu", strict=True)
    capsys.readouterr()
    assert main(["replay", "--format", "ntnu", "--strict", str(capture)]) == 2
    assert "line 1 is not a record (--strict)" in capsys.readouterr().err


def test_two_runs_in_one_file_are_two_segments(ntnu_run, tmp_path):
    """A second `initializing hardware..` and t from 0 again: two runs, each its own log;
    --segment picks one, replay takes every one."""
    params, t, states = ntnu_run
    half = t.size // 2
    first = _ntnu_columns(params, t[:half], states[:half])
    second = _ntnu_columns(params, t[half:] - t[half], states[half:], seed=1)
    capture = tmp_path / "two.log"
    capture.write_bytes(_capture([_record_lines(first), _record_lines(second)], done=True))
    logs = read_logs(capture, "ntnu")
    assert [log.capture["segment"] for log in logs] == [0, 1]
    assert logs[1].t[0] < 1.0 and logs[0].t[-1] > 10.0
    assert read_log(capture, "ntnu", segment=1).t[0] == logs[1].t[0]
    with pytest.raises(UserInputError, match="--segment 2: .* holds 2 run"):
        read_log(capture, "ntnu", segment=2)
    # pooled: every window of both runs; per run, what each replays alone
    pooled = replay(params, logs, horizon=0.5)
    alone = [replay(params, log, horizon=0.5) for log in logs]
    assert pooled["windows"] == sum(r["windows"] for r in alone)
    for row, single in zip(pooled["logs"], alone, strict=True):
        assert (row["windows"], row["median_rad"]) == (single["windows"],
                                                       single["phi_err_median_rad"])  # fmt: skip
    out = tmp_path / "r.json"
    assert (
        main(["replay", "--format", "ntnu", "--robot", "ntnu", str(capture), "--json", str(out)])
        == 0
    )
    assert json.loads(out.read_text())["windows"] == pooled["windows"]
    assert main(["replay", "--format", "ntnu", "--robot", "ntnu", "--segment", "1", str(capture),
                 "--json", str(out)]) == 0  # fmt: skip
    assert json.loads(out.read_text())["windows"] == alone[1]["windows"]
