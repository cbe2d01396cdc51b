"""The closed loop in the viewer (butterfly_mj.mujoco.viewer, butterfly-mj view)."""

import contextlib
import json
import math
import os
import shutil
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.mujoco.viewer import KEY_PAUSE, KEY_RESET, run_viewer


class ScriptedViewer:
    """A stand-in for mujoco.viewer's passive handle: presses keys at given syncs and records
    the state each sync shows."""

    def __init__(self, model, data, key_callback, script, syncs):
        self.data, self.key, self.script, self.left = data, key_callback, script, syncs
        self.user_scn = mujoco.MjvScene(model, maxgeom=1000)
        self.shown, self.closed = [], False

    def lock(self):
        return contextlib.nullcontext()

    def is_running(self):
        return self.left > 0 and not self.closed

    def sync(self):
        self.shown.append(self.data.qpos.copy())
        for code in self.script.get(len(self.shown), ()):
            self.key(code)
        self.left -= 1

    def close(self):
        self.closed = True


def test_pause_holds_the_state_and_reset_returns_to_the_start(params):
    sim = ButterflyMujoco.from_params(params)
    x0 = np.array([0.0, 0.3, 0.0, 0.0])
    made = {}

    def launch(model, data, key_callback):
        made["viewer"] = ScriptedViewer(
            model, data, key_callback, {3: [KEY_PAUSE], 6: [KEY_PAUSE], 9: [KEY_RESET]}, 12
        )
        return made["viewer"]  # fmt: skip

    path = np.array([[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [-0.1, 0.0, 0.0]])
    out = run_viewer(sim, lambda x: 0.0, x0, path=path, launch=launch)
    viewer, shown = made["viewer"], made["viewer"].shown
    assert viewer.closed and viewer.user_scn.ngeom == len(path)
    assert out["resets"] == 1 and out["frames"] == 12 and out["steps_without_contact"] == 0
    # paused after the 3rd sync: the 4th to 6th show the same state; running again after
    assert np.array_equal(shown[3], shown[4]) and np.array_equal(shown[4], shown[5])
    assert not np.array_equal(shown[5], shown[6])
    # the reset after the 9th sync: the 10th frame is one frame from the start, like the 1st
    np.testing.assert_allclose(shown[9], shown[0], atol=1e-12)
    # 9 running frames, each of whole 1 ms control periods covering 1/60 s (17 periods)
    assert out["simulated_s"] == pytest.approx(9 * math.ceil(1000 / 60) / 1000)


def test_view_without_a_display_says_so_and_exits_2():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    run = subprocess.run([sys.executable, "-m", "butterfly_mj.cli", "view", "--controller", "none"],
                         env=env, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        "butterfly-mj view: error: display: no display: DISPLAY is not set (run it on a desktop,"
        " or under xvfb-run)"
    ]


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs Xvfb (.ci/run installs it)")
def test_view_opens_under_a_virtual_display_and_rolls_the_ball(tmp_path):
    out = tmp_path / "view.json"
    argv = ["xvfb-run", "-a", "-s", "-screen 0 1024x768x24", sys.executable, "-m",
            "butterfly_mj.cli", "view", "--duration", "0.5", "--json", str(out)]  # fmt: skip
    run = subprocess.run(argv, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    summary = json.loads(out.read_text())
    assert summary["simulated_s"] >= 0.5 and summary["frames"] >= 10
    assert summary["steps_without_contact"] == 0 and summary["engine_contact"]
