"""`butterfly-mj --help` and an episode whose set-up is cached start without the heavy optional
libraries (cvxpy, matplotlib, OpenCV, trimesh): each is imported only by the work that needs it."""

import os
import subprocess
import sys

HEAVY = ("cvxpy", "matplotlib", "cv2", "trimesh")

PROBE = """
import sys
from butterfly_mj.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print("HEAVY=" + ",".join(m for m in {heavy!r} if m in sys.modules), file=sys.stderr)
"""


def _heavy_modules(args, cache_dir):
    env = dict(os.environ, BUTTERFLY_MJ_CACHE=str(cache_dir))
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(heavy=HEAVY), *args],
        env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    line = next(x for x in out.stderr.splitlines() if x.startswith("HEAVY="))
    return [m for m in line.removeprefix("HEAVY=").split(",") if m]


def test_help_and_a_cached_episode_skip_the_heavy_libraries(tmp_path):
    assert _heavy_modules(["--help"], tmp_path) == []
    episode = ["episode", "--duration", "0.1", "--no-progress", "--json", str(tmp_path / "e.json")]
    _heavy_modules(episode, tmp_path)  # fills the cache
    assert _heavy_modules(episode, tmp_path) == []
    # The probe can fail: a command that draws does import matplotlib.
    assert "matplotlib" in _heavy_modules(["plan", "--plot", str(tmp_path)], tmp_path)
