"""The v0.1 episode loop, run beside today's: its own code, from the git history.

The reference row of issue "performance close to the floor" is the single-episode loop of the
flat v0.1 layout (commit ``BASELINE_COMMIT``, before the engine core). Copying that loop into the
benchmarks would measure a copy; instead its tree is extracted with ``git archive`` into a
temporary folder and the loop runs there, in a subprocess, with its own model folder and
settings (dt = 1 ms), on the same machine in the same run as the rows it is compared with.
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASELINE_COMMIT = "101db75847b2b81a0795fc6bd059acf0913a62dd"

_SCRIPT = """
import json, sys, time
import numpy as np
import butterfly_mj
assert butterfly_mj.__file__.startswith(sys.argv[1]), butterfly_mj.__file__
from butterfly_mj.params import RobotParams
from butterfly_mj.mujoco_model import ButterflyMujoco
from butterfly_mj.sim import EpisodeConfig, run_episode
from controllers.lqr import orbit_from_preset
from controllers.synthesis import stabilize
params = RobotParams()
orbit = orbit_from_preset(params, "designed")
ctrl = stabilize(orbit, Q=EPISODE_Q).controller
sim = ButterflyMujoco.from_params(params)
duration, repeat = float(sys.argv[2]), int(sys.argv[3])
cpu = []
for _ in range(repeat):
    start = time.process_time()
    log = run_episode(sim, ctrl, np.zeros(4), EpisodeConfig(duration=duration))
    cpu.append(time.process_time() - start)
print(json.dumps({"cpu_s": cpu, "steps": int(round(duration / sim.model.opt.timestep)),
                  "dt": float(sim.model.opt.timestep)}))
"""


def baseline_episode(duration: float, repeat: int) -> dict | None:
    """CPU seconds of ``repeat`` v0.1 episodes of ``duration`` simulated seconds from rest on
    the designed orbit (Q = 1,1,10), or None without the git history (a shallow copy)."""
    archive = subprocess.run(
        ["git", "archive", "--format=tar", BASELINE_COMMIT, "butterfly_mj", "controllers",
         "models"],
        cwd=ROOT, capture_output=True, check=False,
    )  # fmt: skip
    if archive.returncode != 0:
        return None
    with tempfile.TemporaryDirectory(prefix="butterfly-mj-v01-") as tmp:
        with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
            tar.extractall(tmp, filter="data")
        env = dict(os.environ, PYTHONPATH=tmp, BUTTERFLY_MJ_CACHE="off")
        # -I would drop PYTHONPATH; the old tree is put first on sys.path instead.
        code = f"import sys; sys.path.insert(0, {tmp!r}); exec({_SCRIPT!r})"
        out = subprocess.run(
            [sys.executable, "-c", code, tmp, str(duration), str(repeat)],
            cwd=tmp, env=env, capture_output=True, text=True, check=True,
        )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])
