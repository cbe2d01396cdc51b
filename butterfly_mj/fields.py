"""Settings declared once: each dataclass field carries its help, unit and admissible range.

The library validates a settings object against its declaration (:func:`check`), and the CLI
builds its options from the same declaration (:func:`add_options`, :func:`from_args`), so a range
is written in one place and the command line, its ``--help`` and the Python API agree.

>>> import dataclasses
>>> @dataclasses.dataclass(frozen=True)
... class Demo:
...     rate: float = setting(60.0, "frames per second [Hz]", lo=1, hi=1000)
...     def __post_init__(self):
...         check(self)
>>> Demo(rate=0.5)
Traceback (most recent call last):
...
butterfly_mj.errors.UserInputError: --rate: must lie in [1, 1000], got 0.5
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import math
import re
from collections.abc import Callable, Iterable, Sequence
from typing import Any, NoReturn

from butterfly_mj.errors import UserInputError
from butterfly_mj.io import check_log_stem, check_output_dir, check_output_file

__all__ = ["Parser", "setting", "settings_section", "check", "flag_of", "add_options",
           "add_option", "from_args", "size", "out_file", "out_dir", "log_stem"]  # fmt: skip


def _declaration(
    help: str,
    *,
    lo: float | None = None,
    hi: float | None = None,
    open_lo: bool = False,
    kind: Callable[[str], Any] = float,
    choices: Sequence[str] | None = None,
    flag: str | None = None,
    optional: bool = False,
) -> dict[str, Any]:
    meta = dict(help=help, lo=lo, hi=hi, open_lo=open_lo, kind=kind, flag=flag, optional=optional)
    meta["choices"] = tuple(choices) if choices else None
    return meta


def setting(default: Any, help: str, **declaration: Any) -> Any:
    """A dataclass field with its declaration: ``lo``, ``hi`` (``open_lo``: lo excluded),
    ``kind`` (float, int, bool (a switch), str, or a parser of text), ``choices``, ``flag``
    (default ``--name``), ``optional`` (None is admitted)."""
    return dataclasses.field(
        default=default, metadata={"setting": _declaration(help, **declaration)}
    )


def _declared(cls: Any) -> dict[str, tuple[dataclasses.Field, dict]]:
    return {
        f.name: (f, f.metadata["setting"])
        for f in dataclasses.fields(cls)
        if "setting" in f.metadata
    }


def flag_of(name: str, meta: dict) -> str:
    return meta["flag"] or "--" + name.replace("_", "-")


def _range(meta: dict) -> str:
    lo, hi = meta["lo"], meta["hi"]
    left = "(" if meta["open_lo"] or lo is None else "["
    return f"{left}{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"


def settings_section(cls: Any) -> str:
    """A NumPy-style "Parameters" section of the declared settings of ``cls`` that its docstring
    does not describe itself (name, type, default, the declaration's help and range, the
    command-line flag): one source for ``--help``, the checks and the documentation.

    Parameters
    ----------
    cls : type
        A dataclass with :func:`setting` fields (others give "").

    Returns
    -------
    str
        The section (with its heading, after a blank line), or "" when there is nothing to add.
    """
    if not dataclasses.is_dataclass(cls):
        return ""
    own = inspect.getdoc(cls) or ""
    lines = []
    for name, (field, meta) in _declared(cls).items():
        if re.search(rf"^[\w, ]*\b{re.escape(name)}\b[\w, ]* :", own, flags=re.M):
            continue  # described in the docstring already
        if meta["choices"]:
            kind = "{" + ", ".join(repr(c) for c in meta["choices"]) + "}"
        else:
            kind = getattr(meta["kind"], "__name__", "str")
        kind += ", optional" if meta["optional"] else ""
        rule = "" if meta["choices"] or meta["kind"] in (bool, str) else f" In {_range(meta)}."
        flag = flag_of(name, meta)
        where = f"; ``{flag}``" if flag.startswith("--") else ""
        text = f"{meta['help']} (default {field.default!r}{where}).{rule}"
        lines += [f"{name} : {kind}", f"    {text}"]
    if not lines:
        return ""
    heading = "Parameters" if "\nParameters\n---" not in "\n" + own else "Other Parameters"
    return "\n".join(["", heading, "-" * len(heading), *lines, ""])


def _check_value(name: str, meta: dict, value: Any) -> Any:
    flag = flag_of(name, meta)
    if value is None and meta["optional"]:
        return None
    if meta["choices"] is not None:
        if value not in meta["choices"]:
            raise UserInputError(
                f"{flag}: expected one of {', '.join(meta['choices'])}, got {value!r}"
            )
        return value
    if meta["kind"] is bool:
        if not isinstance(value, bool):
            raise UserInputError(f"{flag}: must be true or false, got {value!r}")
        return value
    if meta["kind"] not in (float, int):
        return value  # text, or what a custom parser made of it
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UserInputError(f"{flag}: must be a number, got {value!r}")
    if meta["kind"] is int and value != int(value):
        raise UserInputError(f"{flag}: must be a whole number, got {value!r}")
    lo, hi = meta["lo"], meta["hi"]
    below = lo is not None and (value <= lo if meta["open_lo"] else value < lo)
    if not math.isfinite(value) or below or (hi is not None and value > hi):
        raise UserInputError(f"{flag}: must lie in {_range(meta)}, got {value!r}")
    return meta["kind"](value)


def check(obj: Any) -> None:
    """Validate (and normalise the type of) every declared field of a dataclass instance."""
    for name, (_, meta) in _declared(type(obj)).items():
        object.__setattr__(obj, name, _check_value(name, meta, getattr(obj, name)))


def _parse(name: str, meta: dict):
    def convert(text: str) -> Any:
        try:
            value = meta["kind"](text)
        except ValueError as exc:
            what = meta["kind"].__name__
            raise argparse.ArgumentTypeError(f"{text!r} is not a {what} ({exc})") from None
        try:
            return _check_value(name, meta, value)
        except UserInputError as exc:
            raise argparse.ArgumentTypeError(str(exc).split(": ", 1)[1]) from None

    convert.__name__ = meta["kind"].__name__
    return convert


def _add(group: Any, name: str, meta: dict, default: Any) -> None:
    text = meta["help"]
    if meta["kind"] is bool:  # a switch, off by default
        group.add_argument(flag_of(name, meta), dest=name, action="store_true", help=text)
        return
    if meta["choices"] is None and meta["kind"] in (float, int):
        text += f", {_range(meta)}"
    if default is not None and default is not False:
        text += f" (default {default})"
    if meta["choices"]:
        kw: dict[str, Any] = {"choices": meta["choices"]}
    else:
        kw = {"type": _parse(name, meta), "metavar": name.upper()}
    group.add_argument(flag_of(name, meta), dest=name, default=default, help=text, **kw)


def add_options(group: Any, cls: Any, names: Iterable[str] | None = None, **defaults: Any) -> None:
    """Add the declared fields ``names`` (default all) of ``cls`` as options of ``group``;
    ``defaults`` overrides a field's default for this command."""
    declared = _declared(cls)
    for name in names if names is not None else declared:
        field, meta = declared[name]
        _add(group, name, meta, defaults.get(name, field.default))


def add_option(group: Any, flag: str, default: Any, help: str, **declaration: Any) -> None:
    """Add one option declared here rather than on a settings class (same declaration)."""
    name = flag.lstrip("-").replace("-", "_")
    _add(group, name, _declaration(help, flag=flag, **declaration), default)


def from_args(cls: Any, args: argparse.Namespace, **changes: Any) -> Any:
    """An instance of ``cls`` from the parsed options of its declared fields (and ``changes``)."""
    values = {n: getattr(args, n) for n in _declared(cls) if hasattr(args, n)}
    return cls(**{**values, **changes})


class Parser(argparse.ArgumentParser):
    """argparse's parser, its errors one line (``PROG: error: MESSAGE``, exit 2) without the
    usage block (``--help`` shows it)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


# argparse types beyond a field's kind: refused at parse time, the message naming the flag.


def timestep(text: str) -> str | float:
    """An argparse type for --timestep: ``auto`` or seconds in (0, 0.01]."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'auto' or seconds, got {text!r}") from None
    if not (0 < value <= 0.01):
        raise argparse.ArgumentTypeError(f"must lie in (0, 0.01] s, got {text}")
    return value


def size(text: str) -> tuple[int, int]:
    """An argparse type for an image size WIDTHxHEIGHT, 16x16 to 1280x960 px."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected WIDTHxHEIGHT, e.g. 640x480") from None
    if not (16 <= w <= 1280 and 16 <= h <= 960):
        raise argparse.ArgumentTypeError(f"{text}: between 16x16 and 1280x960 px")
    return w, h


def _argtype(check: Callable[..., Any], *rule: Any, name: str = "path") -> Callable[[str], Any]:
    """An argparse type from an :mod:`butterfly_mj.io` output check."""

    def convert(text: str) -> Any:
        try:
            return check(text, *rule)
        except UserInputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = name
    return convert


def out_file(*suffixes: str) -> Callable[[str], Any]:
    """An argparse type for an output file with one of ``suffixes`` (its folder writable)."""
    return _argtype(check_output_file, suffixes, name="file")


out_dir = _argtype(check_output_dir, name="folder")
log_stem = _argtype(check_log_stem, name="stem")
