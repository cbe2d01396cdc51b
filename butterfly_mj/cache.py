"""A content-addressed cache of set-up results: geometry tables, orbits, gains, model folders.

Every entry is keyed by a hash of everything it depends on (its inputs, as JSON, and a fingerprint
of this package's source code), so that any change of parameters, VHC, solver settings or code
misses the cache instead of returning a stale result. Entries are written to a temporary file and
renamed into place, so concurrent writers are safe (the last rename wins, and all write the same
content) and a crash never leaves a torn entry; an entry that cannot be read is recomputed.

The folder is the user cache folder (``platformdirs``), or ``$BUTTERFLY_MJ_CACHE``, or what
:func:`configure` set (the CLI's ``--cache DIR``); ``--no-cache`` (or ``BUTTERFLY_MJ_CACHE=off``)
disables it.

>>> import tempfile
>>> configure(tempfile.mkdtemp())
>>> calls = []
>>> def compute():
...     calls.append(1)
...     return {"answer": 42}
>>> cached("demo", {"x": 1}, compute), cached("demo", {"x": 1}, compute), len(calls)
({'answer': 42}, {'answer': 42}, 1)
>>> configure(None)  # back to the default folder
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import pickle
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from butterfly_mj.errors import UserInputError
from butterfly_mj.io import to_jsonable

__all__ = ["configure", "root", "key", "cached", "entry_dir", "source_fingerprint"]

T = TypeVar("T")
_OFF = {"off", "0", "no", "none", "false"}
_settings: dict[str, Any] = {"directory": None, "enabled": True}


def configure(directory: str | Path | None = None, *, enabled: bool = True) -> None:
    """Use ``directory`` (None: the default) for the cache, or disable it.

    Raises
    ------
    UserInputError
        If ``directory`` names an existing file.
    """
    if directory is not None and os.path.exists(directory) and not os.path.isdir(directory):
        raise UserInputError(f"--cache {directory}: is a file, expected a folder")
    _settings["directory"] = None if directory is None else Path(directory)
    _settings["enabled"] = enabled


def root() -> Path | None:
    """The cache folder, or None when caching is disabled."""
    if not _settings["enabled"]:
        return None
    if _settings["directory"] is not None:
        return _settings["directory"]
    env = os.environ.get("BUTTERFLY_MJ_CACHE")
    if env is not None:
        return None if env.strip().lower() in _OFF else Path(env)
    import platformdirs  # small; imported only when the default folder is needed

    return Path(platformdirs.user_cache_dir("butterfly-mj"))


@functools.lru_cache(maxsize=1)
def source_fingerprint() -> str:
    """Hash of this package's and the controllers' source files: code changes miss the cache."""
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for folder in (here, here.parent / "controllers"):
        for path in sorted(folder.rglob("*.py")) if folder.is_dir() else ():
            digest.update(path.relative_to(folder.parent).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def key(kind: str, inputs: Any) -> str:
    """Hex key of an entry of ``kind`` from its JSON-able ``inputs`` and the source code."""
    text = json.dumps([kind, source_fingerprint(), to_jsonable(inputs)], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def entry_dir(kind: str) -> Path | None:
    """The folder of one kind of entry (created), or None when caching is disabled."""
    base = root()
    if base is None:
        return None
    folder = base / kind
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None  # an unwritable cache only costs time
    return folder


def cached(kind: str, inputs: Any, compute: Callable[[], T]) -> T:
    """``compute()``, or its stored result for the same ``kind``, ``inputs`` and code."""
    folder = entry_dir(kind)
    if folder is None:
        return compute()
    path = folder / f"{key(kind, inputs)}.pkl"
    try:
        with path.open("rb") as fh:
            return pickle.load(fh)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError, ValueError):
        pass  # missing or unreadable: compute it again
    value = compute()
    tmp: str | None = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=folder)
        with os.fdopen(fd, "wb") as fh:
            pickle.dump(value, fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)
    except OSError:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
    return value
