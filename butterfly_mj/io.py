"""Result files: atomic writes, and a set of outputs that appear together or not at all.

A single file is written to a temporary file beside the target, then renamed, so a crash leaves
either the old file or the new one, never a torn one. :class:`Outputs` extends that to every file
of one command: each is staged to its temporary file as soon as it is ready (so a failing plot
fails before anything is published) and all are renamed into place by :meth:`Outputs.commit`; if
the command fails or is interrupted first, the temporary files are removed and no output appears.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from butterfly_mj.errors import UserInputError

#: The one progress signature of the library: called with how many units of work (control
#: steps, episode-steps, episodes, grid points: each function's docstring says which) were done
#: since its last call. The command line turns it into a bar; the library never draws one.
Progress = Callable[[int], None]

__all__ = [
    "Progress",
    "run_interruptibly",
    "exit_if_threads_linger",
    "Report",
    "versions",
    "atomic_path",
    "write_json",
    "save_figure",
    "save_npz",
    "to_jsonable",
    "Outputs",
    "check_output_file",
    "check_output_dir",
    "check_log_stem",
    "interrupt_on_signals",
]


def _writable_folder(folder: Path, what: str) -> None:
    folder = folder if str(folder) else Path(".")
    if not folder.is_dir():
        raise UserInputError(f"{what}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UserInputError(f"{what}: the folder {folder} is not writable")
    try:  # permissions are not the whole story (/proc, a read-only mount): try it
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise UserInputError(
            f"{what}: cannot create files in the folder {folder} ({exc.strerror})"
        ) from None


def check_output_file(path: str | Path, suffixes: tuple[str, ...]) -> Path:
    """``path`` if a file with one of ``suffixes`` can be written there (checked before any work:
    the folder exists and is writable, the path is not a folder); else :class:`UserInputError`."""
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise UserInputError(f"{path}: expected a name ending in {', '.join(suffixes)}")
    if path.is_dir():
        raise UserInputError(f"{path}: is a folder, expected a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise UserInputError(f"{path}: exists and is not writable")
    _writable_folder(path.parent, str(path))
    return path


def check_output_dir(path: str | Path) -> Path:
    """``path`` if figures can be written into it (made at the end if missing)."""
    path = Path(path)
    if path.suffix.lower() in (".png", ".pdf", ".svg", ".json"):
        raise UserInputError(f"{path}: takes a folder (figures are named inside)")
    if path.exists() and not path.is_dir():
        raise UserInputError(f"{path}: is a file, expected a folder")
    _writable_folder(path if path.exists() else path.parent, str(path))
    return path


def check_log_stem(path: str | Path) -> Path:
    """The stem of a log (``STEM.npz`` and ``STEM.meta.json``; a given ``.npz`` is dropped)."""
    path = Path(path)
    path = path.with_suffix("") if path.suffix == ".npz" else path
    if path.is_dir():
        raise UserInputError(f"{path}: is a folder, expected a file stem")
    _writable_folder(path.parent, str(path))
    return path


def _temporary_beside(path: Path, suffix: str) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    tmp_path = Path(tmp)
    tmp_path.chmod(0o666 & ~umask)  # mkstemp creates 0600; results are meant to be shared
    return tmp_path


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path in the target's folder; rename it onto ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp_path = _temporary_beside(path, suffix or path.suffix)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def to_jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays and dataclasses (recursively) to plain JSON types; NaN/inf
    become None."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_jsonable(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, np.str_):
        return str(value)
    return value


def _json_text(data: dict[str, Any]) -> str:
    return json.dumps(to_jsonable(data), indent=2) + "\n"


def write_json(path: str | Path, data: dict[str, Any]) -> None:
    """Write ``data`` as indented JSON, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(_json_text(data))


def _write_figure(fig: Any, tmp: Path, fmt: str, **kwargs: Any) -> None:
    import matplotlib.pyplot as plt

    try:
        fig.savefig(tmp, format=fmt, **kwargs)
    finally:
        plt.close(fig)  # figures are made for one file; keeping them open leaks memory


def save_figure(fig: Any, path: str | Path, **kwargs: Any) -> None:
    """Save a matplotlib figure atomically (the format follows the file suffix) and close it."""
    path = Path(path)
    with atomic_path(path) as tmp:
        _write_figure(fig, tmp, path.suffix.lstrip(".") or "png", **kwargs)


def save_npz(path: str | Path, **arrays: Any) -> None:
    """Save arrays to a compressed ``.npz`` atomically."""
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez_compressed(tmp, **arrays)


#: Signals the command line's handlers received. Python drops an exception raised inside a
#: ``__del__`` method (a renderer's, say) when a signal lands there, so the handler's
#: KeyboardInterrupt can be lost; the record still stops :meth:`Outputs.commit`.
_SIGNALS: list[int] = []


def record_signal(signum: int | None) -> None:
    """Note that the process received ``signum`` (None: forget every signal noted)."""
    if signum is None:
        _SIGNALS.clear()
    else:
        _SIGNALS.append(signum)


def received_signal() -> int | None:
    """The first signal noted by :func:`record_signal`, or None."""
    return _SIGNALS[0] if _SIGNALS else None


@contextlib.contextmanager
def interrupt_on_signals() -> Iterator[None]:
    """SIGINT and SIGTERM, inside: note the signal (:func:`record_signal`), then raise
    KeyboardInterrupt so that cleanup in ``finally`` runs; the old handlers come back after."""
    import signal

    def interrupt(signum, frame) -> None:
        record_signal(signum)
        if _in_import(frame):
            # Raised inside importlib's lock callbacks, the KeyboardInterrupt would be printed
            # as "Exception ignored" with a traceback and lost: raise it once the import is done.
            signal.signal(signal.SIGALRM, lambda _s, later: interrupt(signum, later))
            signal.setitimer(signal.ITIMER_REAL, 0.01)
            return
        raise KeyboardInterrupt()

    record_signal(None)
    previous = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    previous[signal.SIGALRM] = signal.getsignal(signal.SIGALRM)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _in_import(frame) -> bool:
    """True when ``frame`` or a caller of it is in the import machinery."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


class Outputs:
    """The files of one command, published together by :meth:`commit` (see the module
    docstring). Use as a context manager: leaving it with an exception discards the staged
    files.

    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> with Outputs() as out:
    ...     _ = out.json(folder / "a.json", {"x": 1})
    ...     print((folder / "a.json").exists())   # staged, not yet published
    ...     _ = out.commit()
    False
    >>> (folder / "a.json").read_text().strip().splitlines()[1]
    '  "x": 1'
    """

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path]] = []

    def stage(self, path: str | Path, write: Callable[[Path], None], suffix: str = "") -> Path:
        """Write the file of ``path`` with ``write(temporary_path)`` now; publish it at commit."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _temporary_beside(path, suffix or path.suffix)
        self._staged.append((tmp, path))
        write(tmp)
        return path

    def json(self, path: str | Path, data: dict[str, Any]) -> Path:
        return self.stage(path, lambda tmp: tmp.write_text(_json_text(data)))

    def figure(self, path: str | Path, fig: Any, **kwargs: Any) -> Path:
        fmt = Path(path).suffix.lstrip(".") or "png"
        return self.stage(path, lambda tmp: _write_figure(fig, tmp, fmt, **kwargs))

    def npz(self, path: str | Path, **arrays: Any) -> Path:
        return self.stage(path, lambda tmp: np.savez_compressed(tmp, **arrays), ".npz")

    def reserve(self, path: str | Path) -> Path:
        """A temporary file beside ``path`` for the caller to write (e.g. a video while it is
        rendered); it is published as ``path`` at commit."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _temporary_beside(path, path.suffix)
        self._staged.append((tmp, path))
        return tmp

    @property
    def paths(self) -> list[Path]:
        return [path for _, path in self._staged]

    def commit(self) -> list[Path]:
        """Rename every staged file into place; returns the published paths.

        Raises KeyboardInterrupt instead if the process received a signal (see
        :func:`record_signal`): an interrupted command publishes nothing."""
        if _SIGNALS:
            raise KeyboardInterrupt(f"signal {_SIGNALS[0]}")
        published = []
        for tmp, path in self._staged:
            os.replace(tmp, path)
            published.append(path)
        self._staged = []
        return published

    def discard(self) -> None:
        for tmp, _ in self._staged:
            tmp.unlink(missing_ok=True)
        self._staged = []

    def __enter__(self) -> Outputs:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.discard()


#: The name prefix of :func:`run_interruptibly`'s worker threads.
_INTERRUPTIBLE = "interruptible "


def run_interruptibly(
    func: Callable[..., Any], *args: Any, poll_s: float = 0.1,
    tick: Callable[[float], Any] | None = None, **kwargs: Any,
) -> Any:  # fmt: skip
    """``func(*args, **kwargs)`` in a worker thread while the main thread waits, so that a
    Ctrl-C ends the wait within ``poll_s`` even while ``func`` is inside a long call into C
    (Python runs signal handlers in the main thread, between its own bytecodes: a solver's C
    call would otherwise hold the interrupt until it returns). The worker is a daemon: an
    interrupted command exits without it. Called off the main thread, ``func`` runs inline.
    Exceptions of ``func`` are raised here. ``tick`` gets the seconds waited, every ``poll_s``
    (an elapsed-time progress bar for a call that reports nothing itself)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return func(*args, **kwargs)
    outcome: dict[str, Any] = {}

    def work() -> None:
        try:
            outcome["value"] = func(*args, **kwargs)
        except BaseException as exc:  # handed to the waiting thread
            outcome["error"] = exc

    worker = threading.Thread(target=work, name=f"{_INTERRUPTIBLE}{func.__name__}", daemon=True)
    worker.start()
    last = time.monotonic()
    while worker.is_alive():
        worker.join(poll_s)
        if tick is not None:
            now = time.monotonic()
            tick(now - last)
            last = now
    if "error" in outcome:
        raise outcome["error"]
    return outcome["value"]


def exit_if_threads_linger(code: int) -> None:
    """End the process now with ``code`` when threads other than the main one still run (an
    interrupted Dask task in a local cluster's thread; a :func:`run_interruptibly` worker still
    inside a solver's native call, which the interpreter's shutdown would kill mid-call:
    Clarabel's Rust then aborts the process, "FATAL: exception not rethrown", exit -6 instead
    of 130) or a Dask client was opened (its exit handlers would shut a busy cluster down
    gracefully, for many seconds). For a command's own process after an interrupt, once its
    outputs are cleaned up."""
    import threading

    if "distributed" in sys.modules or any(
        t.is_alive() and (not t.daemon or t.name.startswith(_INTERRUPTIBLE))
        for t in threading.enumerate() if t is not threading.main_thread()
    ):  # fmt: skip
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def versions() -> dict[str, str]:
    """The versions a result came from: MuJoCo's and this package's (every --json has them)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for key, dist in (("mujoco", "mujoco"), ("butterfly_mj", "butterfly-mj")):
        try:
            out[key] = version(dist)
        except PackageNotFoundError:
            out[key] = "unknown"
    return out


@dataclasses.dataclass
class Report:
    """What a study returns for a command to publish: a title, the JSON summary, figures made on
    demand (name -> function returning a matplotlib figure, so nothing is drawn unless asked) and
    an optional log writer ``log(outputs, stem)``; ``exit_code`` is the command's (1: the study
    ran and its answer is negative, e.g. no robust orbit exists).
    """

    title: str
    summary: dict[str, Any]
    figures: dict[str, Callable[[], Any]] = dataclasses.field(default_factory=dict)
    log: Callable[[Outputs, Path], None] | None = None
    exit_code: int = 0

    #: Summary entries left to the JSON (too long for a terminal).
    LONG = (
        "params",
        "details",
        "table",
        "calibration",
        "camera",
        "error_vs_horizon",
        "trace",
        "log",
        "logs",
        "survival",
        "confusion",
        "disagreeing_episodes",
    )

    def publish(
        self,
        *,
        json_path: Path | None = None,
        plot_dir: Path | None = None,
        log_stem: Path | None = None,
        out: Outputs | None = None,
        quiet: bool = False,
    ) -> list[Path]:
        """Print the report (unless ``quiet``) and publish the summary as ``json_path``, every
        figure into the folder ``plot_dir`` and the log as ``log_stem``, together or not at all
        (in ``out`` when the caller already staged files there); the paths written."""
        if not quiet:
            print(self.text())
        with out or Outputs() as staged:
            if json_path:
                staged.json(json_path, {**self.summary, "versions": versions()})
            for name, draw in self.figures.items() if plot_dir else ():
                staged.figure(Path(plot_dir) / name, draw(), dpi=120)
            if log_stem and self.log is not None:
                self.log(staged, Path(log_stem))
            written = staged.commit()
        for path in written:
            print(f"  wrote {path}")
        return written

    def text(self) -> str:
        """The title and one line per summary entry, as the command line prints them."""
        width = max((len(k) for k in self.summary), default=0)
        lines = [self.title]
        for key, value in self.summary.items():
            if key not in self.LONG:
                shown = f"{value:.6g}" if isinstance(value, float) else value
                lines.append(f"  {key:<{width}}  {shown}")
        return "\n".join(lines)
