"""The package's C extension (``_native.c``), loaded once through ctypes.

The extension is optional: it is built with the package when a C compiler is there. It is used
only when it was built against the headers of the MuJoCo that is loaded (its structs' layouts
must match). This module imports nothing of the package, so that ``import mujoco`` can run the
rim contact's installer (the ``mujoco.plugins`` entry point) cheaply.
"""

from __future__ import annotations

import ctypes
import functools
import importlib.util
import os

__all__ = ["Extension", "load", "switched_off"]


def switched_off(variable: str) -> bool:
    """True when the environment variable ``variable`` is set to 0, off, no or false."""
    return os.environ.get(variable, "1").strip().lower() in ("0", "off", "no", "false")


class Extension:
    """The loaded extension and MuJoCo's shared library.

    Attributes
    ----------
    lib : ctypes.CDLL
        The extension.
    libmujoco : ctypes.CDLL
        The ``libmujoco`` the ``mujoco`` package loaded (the same handle: dlopen of the same file).
    reason : str
        Empty when usable; otherwise why not (for the one message the package prints).
    """

    def __init__(self, lib: ctypes.CDLL | None, libmujoco: ctypes.CDLL | None, reason: str):
        self.lib, self.libmujoco, self.reason = lib, libmujoco, reason

    @property
    def usable(self) -> bool:
        return self.lib is not None


@functools.lru_cache(maxsize=1)
def load() -> Extension:
    """The extension (see :class:`Extension`); never raises."""
    import mujoco

    spec = importlib.util.find_spec("butterfly_mj.mujoco._native")
    if spec is None or spec.origin is None:
        return Extension(None, None, "the C extension is not built (no C compiler at install)")
    try:
        lib = ctypes.CDLL(spec.origin)
    except OSError as exc:
        return Extension(None, None, f"the C extension does not load: {exc}")
    version = mujoco.mj_version()
    if lib.butterfly_header_version() != version:
        return Extension(
            None,
            None,
            f"the C extension was built against MuJoCo headers {lib.butterfly_header_version()},"
            f" but MuJoCo {version} is loaded (reinstall butterfly-mj)",
        )
    path = os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}")
    try:
        libmujoco = ctypes.CDLL(path)
    except OSError as exc:
        return Extension(None, None, f"MuJoCo's shared library does not load: {exc}")
    return Extension(lib, libmujoco, "")
