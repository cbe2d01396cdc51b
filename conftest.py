"""The test session's environment, for the tests and the doctests of the package alike.

BLAS is pinned to one thread (threads only add noise on two cores); the set-up cache is a fresh
folder of the session, so that no test reads a result an earlier run of other code left behind;
figures are drawn headless.
"""

import os
import tempfile

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ["BUTTERFLY_MJ_CACHE"] = tempfile.mkdtemp(prefix="butterfly_mj_test_cache_")


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: long physics checks, run by `make test-all`")
