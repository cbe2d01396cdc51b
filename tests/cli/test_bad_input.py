"""Bad input on every command: exit 2, one line on stderr naming the flag, no file written.

The table crosses the classes of mistakes a campaign of bad inputs found (output paths, parameter
files, parameter overrides, numbers out of range, options that do not apply) with the commands
that take them. Every case must be refused before any work starts, so the whole table runs in
seconds.
"""

import math
import os

import pytest

from butterfly_mj.cli import main

#: How each command is called (its required arguments); outputs go below the working folder.
COMMANDS = {
    "verify": ["verify", "fixed-ball"],
    "plan": ["plan"],
    "design": ["design"],
    "stabilize": ["stabilize"],
    "simulate": ["simulate"],
    "mjcf": ["mjcf", "--out", "model_out"],
    "validate-mujoco": ["validate-mujoco"],
    "episode": ["episode"],
    "crossval": ["crossval"],
    "roa": ["roa"],
    "demo": ["demo", "--out", "demo_out"],
    "camera calibrate": ["camera", "calibrate"],
    "camera budget": ["camera", "budget"],
}
WITH_PLOT = {"verify", "plan", "stabilize", "simulate", "validate-mujoco", "crossval", "roa",
             "camera budget"}  # fmt: skip
WITH_LOG = {"episode", "roa"}
WITH_VHC = {"plan", "stabilize", "simulate", "episode", "crossval", "roa", "camera calibrate",
            "camera budget"}  # fmt: skip
WITH_CONTROL = {"stabilize", "simulate", "episode", "crossval", "roa", "camera calibrate",
                "camera budget"}  # fmt: skip
TIMED = {"verify", "simulate", "episode", "roa", "camera budget"}
ENGINE = {"episode", "crossval", "roa", "camera calibrate", "camera budget"}

#: (class, the arguments, the flag the message must name) for every command.
EVERY_COMMAND = [
    ("json suffix", ["--json", "summary.txt"], "--json"),
    ("json is a folder", ["--json", "a_folder"], "--json"),
    ("json folder missing", ["--json", "missing/summary.json"], "--json"),
    ("params is a folder", ["--params", "a_folder"], "--params"),
    ("params not UTF-8", ["--params", "binary.toml"], "--params"),
    ("params not TOML", ["--params", "broken.toml"], "--params"),
    ("params missing", ["--params", "nowhere.toml"], "--params"),
    ("param unknown name", ["--param", "mass=0.003"], "--param"),
    ("param not a number", ["--param", "m=heavy"], "--param"),
    ("param out of range", ["--param", "m=-1"], "--param"),
    ("param malformed", ["--param", "m"], "--param"),
    ("robot unknown", ["--robot", "lab9"], "--robot"),
    ("cache is a file", ["--cache", "a_file"], "--cache"),
]
SOME_COMMANDS = [
    (WITH_PLOT, "plot is a file name", ["--plot", "figure.png"], "--plot"),
    (WITH_PLOT, "plot is an existing file", ["--plot", "a_file"], "--plot"),
    (WITH_LOG, "log is a folder", ["--log", "a_folder"], "--log"),
    (WITH_VHC, "vhc unknown", ["--vhc", "circle"], "--vhc"),
    (WITH_VHC, "b for surov2015", ["--vhc", "surov2015", "--b", "0.1"], "--b"),
    (WITH_VHC, "phidot0 zero", ["--phidot0", "0"], "--phidot0"),
    (WITH_VHC, "phidot0 not finite", ["--phidot0", "nan"], "--phidot0"),
    (WITH_CONTROL, "Q not positive", ["--Q", "1,0,1"], "--Q"),
    (WITH_CONTROL, "Q malformed", ["--Q", "1,1"], "--Q"),
    (WITH_CONTROL, "gamma zero", ["--gamma", "0"], "--gamma"),
    (WITH_CONTROL, "solver unknown", ["--solver", "magic"], "--solver"),
    (WITH_CONTROL, "fourier too large", ["--fourier", "100000"], "--fourier"),
    (WITH_CONTROL, "gains unknown", ["--gains", "discrete"], "--gains"),
    (WITH_CONTROL, "torque limit negative", ["--torque-limit", "-1"], "--torque-limit"),
    (TIMED, "duration huge", ["--duration", "1e9"], "--duration"),
    (TIMED, "duration negative", ["--duration", "-1"], "--duration"),
    (ENGINE, "control rate zero", ["--control-rate", "0"], "--control-rate"),
    (ENGINE, "seed negative", ["--seed", "-3"], "--seed"),
]  # fmt: skip
ONE_COMMAND = [
    ("simulate", "tol negative", ["--tol", "-1"], "--tol"),
    ("simulate", "model unknown", ["--model", "mujoco"], "--model"),
    ("episode", "fps zero", ["--fps", "0"], "--fps"),
    ("episode", "fps zero with a video", ["--fps", "0", "--video", "v.mp4"], "--fps"),
    ("episode", "video suffix", ["--video", "v.avi"], "--video"),
    ("episode", "width too large", ["--width", "5000"], "--width"),
    ("episode", "camera unknown", ["--camera", "top"], "--camera"),
    ("episode", "sensor unknown", ["--sensor", "lidar"], "--sensor"),
    ("episode", "camera size", ["--camera-size", "0x0"], "--camera-size"),
    ("episode", "camera rate zero", ["--camera-rate", "0"], "--camera-rate"),
    ("episode", "camera noise negative", ["--camera-noise", "-1e-3"], "--camera-noise"),
    ("episode", "camera dropout one", ["--camera-dropout", "1"], "--camera-dropout"),
    ("episode", "camera jitter huge", ["--camera-jitter", "1"], "--camera-jitter"),
    ("episode", "camera bias huge", ["--camera-bias", "0.5"], "--camera-bias"),
    (
        "episode",
        "calibration missing",
        ["--camera-calibration", "none.json"],
        "--camera-calibration",
    ),
    (
        "episode",
        "calibration not JSON",
        ["--camera-calibration", "broken.toml"],
        "--camera-calibration",
    ),
    ("episode", "estimator psd negative", ["--estimator-psd", "-1"], "--estimator-psd"),
    ("episode", "camera option without a camera", ["--camera-rate", "30"], "--sensor"),
    ("camera calibrate", "rate zero", ["--camera-rate", "0"], "--camera-rate"),
    ("camera calibrate", "size", ["--camera-size", "2000x10"], "--camera-size"),
    ("camera calibrate", "periods zero", ["--periods", "0"], "--periods"),
    ("camera budget", "workers zero", ["--workers", "0"], "--workers"),
    ("episode", "log every zero", ["--log-every", "0"], "--log-every"),
    ("episode", "start unknown", ["--start", "somewhere"], "--start"),
    ("roa", "points zero", ["--points", "0"], "--points"),
    ("roa", "tol zero", ["--tol", "0"], "--tol"),
    ("crossval", "periods too few", ["--periods", "1"], "--periods"),
    ("design", "box fraction", ["--box", "m=2"], "--box"),
    ("design", "box name", ["--robust", "--box", "mass=0.1"], "--box"),
    ("design", "families unknown", ["--families", "circles"], "--families"),
    ("design", "fn-min negative", ["--fn-min", "-1"], "--fn-min"),
    ("design", "top zero", ["--top", "0"], "--top"),
    ("plan", "friction bound", ["--friction-max", "-1"], "--friction-max"),
    ("plan", "a parameter that breaks condition 3.7", ["--param", "m=3"], "m = 3.0 (preset"),
    ("plan", "a rim term too curved", ["--param", "rim_cos65=0.001"], "rim (or R_b, d)"),
    ("mjcf", "out is a file", ["--out", "a_file"], "--out"),
    ("demo", "out is a file", ["--out", "a_file"], "--out"),
    ("episode", "json under /proc", ["--json", "/proc/summary.json"], "--json"),
    ("episode", "video under /proc", ["--video", "/proc/v.mp4"], "--video"),
    ("stabilize", "plot under /proc", ["--plot", "/proc/figures"], "--plot"),
    ("episode", "log under /proc", ["--log", "/proc/self/ep"], "--log"),
    ("mjcf", "out holds someone's work", ["--out", "thesis"], "--out"),
    ("mjcf", "torque limit zero", ["--torque-limit", "0"], "--torque-limit"),
    ("verify", "scenario unknown", [], "scenario"),
    (
        "episode",
        "effective radius the model cannot have",
        ["--vhc", "report", "--param", "effective_radius=0.000206875"],
        "effective_radius",
    ),
    (
        "crossval",
        "effective radius the model cannot have",
        ["--param", "effective_radius=0.0105"],
        "R_b and d",
    ),
    (
        "roa",
        "effective radius the model cannot have",
        ["--param", "effective_radius=0.0105"],
        "effective_radius",
    ),
]
#: The commands that read the lab's logs, campaign specs and datasets: (id, argv, the name the
#: message must give).
FILE_INPUTS = [
    *[
        (f"{cmd}: {name}", [cmd, *argv], flag)
        for cmd in ("replay", "fit")
        for name, argv, flag in [
            ("log missing", ["nowhere.csv"], "nowhere.csv"),
            ("log is a folder", ["a_folder"], "a_folder"),
            ("log binary", ["binary.toml"], "not UTF-8"),
            ("log not csv", ["broken.toml"], "no 't' column"),
            ("log empty", ["empty.csv"], "empty"),
            ("log unknown column", ["unknown.csv"], "unknown columns"),
            ("log phi in degrees", ["degrees.csv"], "phi: turns at 57 per second"),
            ("log t in milliseconds", ["ms.csv"], "t: the median sample interval is 10,"),
            ("log not ntnu", ["--format", "ntnu", "good.csv"], "--format csv"),
            ("format unknown", ["--format", "xlsx", "good.csv"], "--format"),
            ("horizon zero", ["--horizon", "0", "good.csv"], "--horizon"),
            ("horizon huge", ["--horizon", "20", "good.csv"], "--horizon"),
            ("camera delay negative", ["--camera-delay", "-1", "good.csv"], "--camera-delay"),
            ("json suffix", ["--json", "out.txt", "good.csv"], "--json"),
            ("plot is a file", ["--plot", "a_file", "good.csv"], "--plot"),
        ]
    ],
    ("replay: engine unknown", ["replay", "--engine", "bullet", "good.csv"], "--engine"),
    ("fit: free unknown", ["fit", "--free", "mass", "good.csv"], "--free"),
    ("fit: holdout one", ["fit", "--holdout", "1", "good.csv"], "--holdout"),
    ("fit: holdout log unknown", ["fit", "--holdout-logs", "run9", "good.csv"], "--holdout-logs"),
    ("fit: every log held out", ["fit", "--holdout-logs", "good", "good.csv"], "--holdout-logs"),
    ("fit: max windows too few", ["fit", "--max-windows", "2", "good.csv"], "--max-windows"),
    ("replay: segment past the runs", ["replay", "--segment", "3", "good.csv"], "--segment 3"),
    ("replay: stride zero", ["replay", "--stride", "0", "good.csv"], "--stride"),
    ("replay: windows suffix", ["replay", "--windows", "w.xlsx", "good.csv"], "--windows"),
    ("campaign run: spec missing", ["campaign", "run", "nowhere.toml"], "SPEC nowhere.toml"),
    ("campaign run: spec binary", ["campaign", "run", "binary.toml"], "not UTF-8"),
    ("campaign run: spec not TOML", ["campaign", "run", "broken.toml"], "not valid TOML"),
    ("campaign run: unknown column", ["campaign", "run", "column.toml"], "mass"),
    ("campaign run: unknown base key", ["campaign", "run", "base.toml"], "[base]"),
    ("campaign run: workers zero", ["campaign", "run", "quick", "--workers", "0"], "--workers"),
    ("campaign run: engine unknown", ["campaign", "run", "quick", "--engine", "ray"], "--engine"),
    ("campaign run: json suffix", ["campaign", "run", "quick", "--json", "q.txt"], "--json"),
    ("campaign run: out is a file", ["campaign", "run", "quick", "--out", "a_file"], "--out"),
    ("campaign run: out under /proc", ["campaign", "run", "quick", "--out", "/proc/q"], "--out"),
    ("campaign report: folder missing", ["campaign", "report", "nowhere"], "DIR nowhere"),
    ("campaign report: not a dataset", ["campaign", "report", "a_folder"], "not a campaign"),
    ("campaign compare: one missing", ["campaign", "compare", "a_folder", "nowhere"], "DIR"),
]


def _cases():
    for command, base in COMMANDS.items():
        for name, extra, flag in EVERY_COMMAND:
            yield pytest.param(base + extra, flag, id=f"{command}: {name}")
        for commands, name, extra, flag in SOME_COMMANDS:
            if command in commands:
                yield pytest.param(base + extra, flag, id=f"{command}: {name}")
    for command, name, extra, flag in ONE_COMMAND:
        base = ["verify", "everything"] if name == "scenario unknown" else COMMANDS[command]
        yield pytest.param(base + extra, flag, id=f"{command}: {name}")


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A working folder with the inputs the cases point at; returns its listing."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a_folder").mkdir()
    (tmp_path / "a_file").write_text("not a folder")
    (tmp_path / "binary.toml").write_bytes(b"\xff\xfe\x00m = 1")
    (tmp_path / "broken.toml").write_text("m = = 1\n")
    (tmp_path / "thesis").mkdir()
    (tmp_path / "thesis" / "chapter1.tex").write_text("years of work")
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "unknown.csv").write_text("t,theta,phi,speed\n0,0,0.1,1\n")
    t = [0.01 * i for i in range(300)]  # 3 s of a rolling ball: enough rows for fit
    rows = [f"{x:.3f},{0.1 * math.sin(x):.6f},{0.2 + x:.6f}" for x in t]
    (tmp_path / "good.csv").write_text("t,theta,phi\n" + "\n".join(rows) + "\n")
    degrees = [f"{x:.3f},{0.1 * math.sin(x):.6f},{math.degrees(0.2 + x):.6f}" for x in t]
    (tmp_path / "degrees.csv").write_text("t,theta,phi\n" + "\n".join(degrees) + "\n")
    ms = [f"{1000 * x:.3f},{0.1 * math.sin(x):.6f},{0.2 + x:.6f}" for x in t]
    (tmp_path / "ms.csv").write_text("t,theta,phi\n" + "\n".join(ms) + "\n")
    (tmp_path / "column.toml").write_text(
        '[campaign]\nname = "c"\n[[axes]]\nkind = "grid"\n"scale.mass" = [1.0]\n'
    )
    (tmp_path / "base.toml").write_text('[campaign]\nname = "c"\n[base]\nspeed = 3\n')
    return tmp_path


def _listing(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize(("argv", "flag"), list(_cases()))
def test_bad_input_exits_2_naming_the_flag_and_writes_nothing(workdir, capsys, argv, flag):
    before = _listing(workdir)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err, "no message"
    assert flag in err[-1], err[-1]
    assert "Traceback" not in "\n".join(err)
    assert _listing(workdir) == before
    assert (workdir / "thesis" / "chapter1.tex").read_text() == "years of work"


@pytest.mark.parametrize(("argv", "needle"), [pytest.param(a, n, id=i) for i, a, n in FILE_INPUTS])
def test_bad_logs_specs_and_datasets_exit_2_naming_them(workdir, capsys, argv, needle):
    """replay, fit and campaign run|report|compare: the file a message is about (and the rule
    it broke), exit 2, no traceback, nothing written."""
    before = _listing(workdir)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and needle in err[-1], err
    assert "Traceback" not in "\n".join(err)
    assert _listing(workdir) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into any folder")
def test_an_unwritable_output_folder_is_refused(workdir, capsys):
    locked = workdir / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        assert main(["plan", "--json", str(locked / "plan.json")]) == 2
        assert "not writable" in capsys.readouterr().err
    finally:
        locked.chmod(0o700)


def test_a_computation_without_an_answer_exits_1(monkeypatch, capsys):
    """errors.NoSolution (here: no stabilising gain) is exit 1 with its message, not a traceback."""
    import controllers.synthesis as synthesis

    def fail(*args, **kwargs):
        raise synthesis.StabilizationError("the closed loop is not stable (spectral radius 1.2)")

    monkeypatch.setattr(synthesis, "stabilize", fail)
    assert main(["stabilize"]) == 1
    err = capsys.readouterr().err
    assert "no solution" in err and "spectral radius 1.2" in err


def test_an_argparse_error_is_one_line(capsys):
    """A range or choice error prints its one line, not argparse's usage block (the README's
    promise: one line naming the flag)."""
    for argv in (["plan", "--fn-min", "-1"], ["episode", "--sensor", "lidar"], ["nowhere"],
                 ["campaign", "run", "quick", "--workers", "0"]):  # fmt: skip
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "error:" in err[0], err


def test_every_json_names_the_versions_it_came_from(tmp_path):
    from importlib.metadata import version

    import mujoco

    out = tmp_path / "plan.json"
    assert main(["plan", "--json", str(out)]) == 0
    import json

    versions = json.loads(out.read_text())["versions"]
    assert versions == {"mujoco": mujoco.__version__, "butterfly_mj": version("butterfly-mj")}


def test_the_package_lists_its_api():
    import butterfly_mj

    assert set(butterfly_mj.__all__) <= set(dir(butterfly_mj))
    assert callable(butterfly_mj.episode)


def test_the_ntnu_robot_on_another_robots_orbit_is_pointed_to_its_own(capsys):
    """--robot ntnu alone plans the report robot's designed orbit, below the NTNU robot's
    separatrix: the message says which orbit is the robot's own."""
    from butterfly_mj.planning.presets import OrbitSpec
    from butterfly_mj.planning.reduced import FeasibilityError

    assert main(["plan", "--robot", "ntnu", "--no-cache"]) == 2
    assert capsys.readouterr().err.strip().endswith("(the ntnu robot's own orbit is --vhc ntnu)")
    assert main(["plan", "--robot", "ntnu", "--vhc", "ntnu", "--no-cache"]) == 0
    from butterfly_mj.model.robots import robot_params

    with pytest.raises(FeasibilityError):  # the kind of error is kept for its catchers
        OrbitSpec("designed").plan(robot_params("ntnu"))
