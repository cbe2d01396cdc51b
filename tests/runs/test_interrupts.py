"""One Ctrl-C ends a campaign run within 2 s, exit 130, one line, no traceback, nothing
half-written: with two local worker processes and on a local Dask cluster, at moments from the
workers' start-up to their chunks. The Ctrl-C goes to the whole process group, as a terminal
sends it (workers included)."""

import os
import signal
import subprocess
import sys
import time

import pytest

SPEC = """
[campaign]
name = "interrupt"
seed = 1
chunk_size = 2

[base]
vhc = "designed"
duration = 6.0

[[axes]]
kind = "random"
n = 16
orbit_phi = [0.0, 6.283185307179586]
"""


def interrupted(argv: list[str], ready, delay: float) -> tuple[int, float, str]:
    """(exit code, seconds from the Ctrl-C to the exit, stderr) of ``argv`` interrupted
    ``delay`` s after ``ready()`` holds."""
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    deadline = time.monotonic() + 120
    while not ready():
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
        time.sleep(0.05)
    time.sleep(delay)
    os.killpg(proc.pid, signal.SIGINT)
    sent = time.monotonic()
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate()
    return proc.returncode, time.monotonic() - sent, err


@pytest.mark.parametrize("engine", ["local", "dask"])
@pytest.mark.parametrize("delay", [0.5, 4.0])
def test_ctrl_c_ends_a_campaign_run_with_workers(tmp_path, engine, delay):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "butterfly_mj.cli", "campaign", "run", str(spec), "--out",
            str(out), "--workers", "2", "--engine", engine]  # fmt: skip
    code, seconds, err = interrupted(argv, (out / "_manifest.json").exists, delay)
    assert code == 130, err
    assert seconds < 2.0, f"{seconds:.1f} s"
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1].endswith("campaign: interrupted")
    assert not list(out.glob(".*")), list(out.iterdir())  # no temporary chunk left


def test_an_unreachable_scheduler_is_refused_before_any_output(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    argv = [sys.executable, "-m", "butterfly_mj.cli", "campaign", "run", str(spec), "--out",
            str(tmp_path / "out"), "--engine", "dask", "--scheduler", "tcp://127.0.0.1:9",
            "--no-progress"]  # fmt: skip
    start = time.monotonic()
    done = subprocess.run(argv, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and time.monotonic() - start < 30
    assert "cannot reach the Dask scheduler within 10 s" in done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "out").exists()


@pytest.mark.parametrize("delay", [2.0, 4.0])
def test_ctrl_c_ends_a_running_lmi_solve(tmp_path, delay):
    """stabilize --solver lmi at M = 80 spends about 8 s inside Clarabel (measured: before the
    solve ran off the main thread, a Ctrl-C at 4 s waited 8 s for it)."""
    argv = [sys.executable, "-m", "butterfly_mj.cli", "stabilize", "--solver", "lmi",
            "--fourier", "80", "--no-cache", "--json", str(tmp_path / "s.json")]  # fmt: skip
    code, seconds, err = interrupted(argv, lambda: True, delay)
    assert code == 130 and seconds < 2.0, (code, seconds, err)
    assert "Traceback" not in err and not list(tmp_path.iterdir())


def test_an_lmi_too_large_to_assemble_is_refused_with_its_estimate():
    from butterfly_mj.cli import main

    start = time.monotonic()
    assert main(["stabilize", "--solver", "lmi", "--fourier", "200", "--samples", "20000",
                 "--no-cache"]) == 2  # fmt: skip
    assert time.monotonic() - start < 30  # before the assembly (which took minutes, 5.6 GB)
