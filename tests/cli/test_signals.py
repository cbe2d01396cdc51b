"""Interrupted runs: SIGTERM and SIGINT end a rendered episode within 2 s with 143 and 130, one
line on stderr, and no output or temporary file left behind."""

import os
import signal
import subprocess
import sys
import time

import pytest


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_an_interrupted_episode_leaves_nothing(tmp_path, sig, code):
    env = dict(os.environ, BUTTERFLY_MJ_CACHE=str(tmp_path / "cache"))
    outputs = ["--video", "out.mp4", "--json", "out.json", "--log", "out"]
    argv = [sys.executable, "-m", "butterfly_mj.cli", "episode", "--duration", "60", *outputs]
    proc = subprocess.Popen(argv, cwd=tmp_path, env=env, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not any(p.suffix == ".mp4" for p in tmp_path.iterdir()):  # rendering has begun
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    proc.send_signal(sig)
    sent = time.monotonic()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code
    assert time.monotonic() - sent < 2.0  # one signal ends it within seconds
    assert err.strip().splitlines()[-1].endswith(("terminated", "interrupted"))
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]
