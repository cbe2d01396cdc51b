"""The NTNU lab robot's logs as the lab writes them: terminal session recordings.

The lab's files are what the Unix ``script`` command recorded while the robot's program ran: a
``Script started on <date>`` line (the date in the machine's locale, possibly not UTF-8), shell
prompts and typed commands full of terminal escape sequences, the program's build output, its
status lines, and the records ``[inf] t=..,torque=..,theta=..,phi=..,dtheta=..,dphi=..,x=..,
y=..``, sometimes interleaved with the controller's own state estimate (``[obs] q1 : <theta>
q2: <phi> dq1: <theta'> dq2: <phi'>`` and then a line with a lone number). Every line ends in
CR LF; a record may follow a ``^C`` on its line; the last record may be cut short, and one in the
middle may stop after a comma; a file may hold two runs (a second ``initializing hardware..``
and ``t`` starting again from 0).

:func:`parse_capture` keeps every record that stands whole (every field the file's records
have, each a number) and counts every other line by kind (:data:`KINDS`); it splits the records
into runs (segments). With ``strict`` it refuses the first line that is not a record, naming it.

>>> text = ("Script started on Mon 01 Jan\\r\\n\\x1b]0;lab@robot: ~\\x07$ ./run.sh\\r\\n"
...         "[inf] initializing hardware..\\r\\n[inf] t=0.1,theta=0.5,phi=1\\r\\n"
...         "^C[inf] t=0.2,theta=0.6,phi=1.1\\r\\n[inf] t=0.3,theta=0.7,ph\\r\\n")
>>> cap = parse_capture(text)
>>> [len(s) for s in cap.segments], cap.skipped
([2], {'script': 1, 'prompt': 1, 'status': 1, 'truncated': 1})
"""

from __future__ import annotations

import dataclasses
import re
from collections import Counter
from typing import Any

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.errors import UserInputError

__all__ = ["Capture", "parse_capture", "KINDS", "strip_terminal", "describe_skipped"]

#: The kinds of lines that are not records, as counted in ``skipped``.
KINDS = ("script", "prompt", "build", "status", "observer", "truncated")

# Terminal control: OSC strings (ESC ] ... BEL or ESC \), CSI sequences (ESC [ params letter),
# other two-byte escapes; removed before a line is classified.
_OSC = re.compile(r"\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)")
_CSI = re.compile(r"\x1b\[[0-?]*[ -/]*[@-~]")
_ESC = re.compile(r"\x1b[@-Z\\-_]")
_RECORD = re.compile(r"\[inf\]\s*(t=.*)$")
_STATUS = re.compile(r"^\s*\[inf\]")
_OBSERVER = re.compile(
    r"\[obs\]\s*q1\s*:\s*(\S+)\s+q2\s*:\s*(\S+)\s+dq1\s*:\s*(\S+)\s+dq2\s*:\s*(\S+)"
)
_LONE_NUMBER = re.compile(r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$")
_BUILD = re.compile(
    r"^\s*(-- |\[\s*\d+%\]|Scanning dependencies|Consolidate compiler|make(\[\d+\])?:)"
)
#: Marks a second ``initializing hardware..`` among the records: a new run starts there.
_RESTART: dict[str, float] = {}
#: A run starts again when t falls back by more than this [s] (repeats and small steps back
#: are the logger's own quirks, not a new run).
_RESTART_S = 1.0


@dataclasses.dataclass
class Capture:
    """What a capture holds.

    Attributes
    ----------
    segments : list of list of dict
        The whole records of each run, in file order, as name -> value.
    skipped : dict
        Lines that are not records, by kind (:data:`KINDS`; only kinds that occur).
    observer : list of (n_k, 5) arrays
        Per segment, the controller's estimate (t, theta, phi, theta', phi'), each dated by
        the record before it (empty arrays when the file has none).
    """

    segments: list[list[dict[str, float]]]
    skipped: dict[str, int]
    observer: list[NDArray[np.float64]]


def strip_terminal(line: str) -> str:
    """A line as the terminal showed it: escape sequences removed, backspaces applied."""
    line = _ESC.sub("", _CSI.sub("", _OSC.sub("", line)))
    if "\b" in line:
        out: list[str] = []
        for ch in line:
            if ch == "\b":
                if out:
                    out.pop()
            else:
                out.append(ch)
        line = "".join(out)
    return line.replace("\r", "")


def _record(body: str) -> dict[str, float] | None:
    """name -> value of a record's body, or None when a field is not ``name=number``."""
    out = {}
    for item in body.split(","):
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            return None
        try:
            out[name.strip()] = float(value)
        except ValueError:
            return None
    return out


def parse_capture(text: str, *, strict: bool = False, where: str = "log") -> Capture:
    """The records, segments, skipped lines and observer estimates of a capture (see the
    module docstring). ``strict``: refuse (:class:`UserInputError`) the first line that is not
    a whole record, naming its number and text; ``where`` names the file in messages."""
    skipped: Counter = Counter()
    records: list[tuple[int, dict[str, float]]] = []  # (segment, record)
    observed: list[tuple[int, tuple[float, ...]]] = []  # (records before it, estimate)
    segment, last_t, after_observer = 0, None, False
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    candidates: list[tuple[int, str, dict[str, float] | None]] = []
    for number, raw in enumerate(lines, start=1):
        line = strip_terminal(raw)
        match = _RECORD.search(line)
        if match:
            candidates.append((number, line, _record(match[1])))
            after_observer = False
            continue
        obs = None
        if after_observer and _LONE_NUMBER.match(line):
            kind = "observer"  # the number the controller prints after its estimate
        elif (obs := _OBSERVER.search(line)) is not None:
            kind = "observer"
            try:
                observed.append((len(candidates), tuple(float(v) for v in obs.groups())))
            except ValueError:
                pass
        elif line.startswith(("Script started on", "Script done on")):
            kind = "script"
        elif _BUILD.match(line):
            kind = "build"
        elif _STATUS.match(line):
            kind = "status"
            if "initializing hardware" in line and candidates:
                candidates.append((number, "", _RESTART))
        else:
            kind = "prompt"
        after_observer = obs is not None
        if strict and line.strip():
            raise UserInputError(
                f"{where}: line {number} is not a record (--strict): {raw.strip()[:80]!r}"
            )
        skipped[kind] += 1
    # A whole record has every field the file's records have (the most common set).
    sets = Counter(frozenset(r) for _, _, r in candidates if r and r is not _RESTART)
    full = max(sets, key=lambda s: (sets[s], len(s))) if sets else frozenset()
    obs_at: dict[int, list[tuple[float, ...]]] = {}
    for index, values in observed:
        obs_at.setdefault(index, []).append(values)
    observer: list[list[tuple[float, ...]]] = [[]]
    for index, (number, line, rec) in enumerate(candidates):
        if rec is _RESTART:
            if records and records[-1][0] == segment:
                segment += 1
                observer.append([])
            last_t = None
            continue
        if rec is None or frozenset(rec) != full or "t" not in rec or "theta" not in rec:
            if strict:
                raise UserInputError(f"{where}: line {number} is a record cut short (--strict):"
                                     f" {line.strip()[:80]!r}")  # fmt: skip
            skipped["truncated"] += 1
            continue
        if last_t is not None and rec["t"] < last_t - _RESTART_S:
            segment += 1
            observer.append([])
        last_t = rec["t"] if last_t is None else max(last_t, rec["t"])
        records.append((segment, rec))
        for values in obs_at.get(index + 1, []):  # the estimate printed after this record
            observer[segment].append((rec["t"], *values))
    segments: list[list[dict[str, float]]] = [[] for _ in range(segment + 1)]
    for seg, rec in records:
        segments[seg].append(rec)
    keep = [i for i, s in enumerate(segments) if s]
    return Capture(
        segments=[segments[i] for i in keep],
        skipped={k: int(skipped[k]) for k in KINDS if skipped[k]},
        observer=[np.array(observer[i], dtype=float).reshape(-1, 5) for i in keep],
    )


def describe_skipped(skipped: dict[str, Any]) -> str:
    """One line: what was skipped, by kind."""
    if not skipped:
        return "every line a record"
    return "skipped " + ", ".join(f"{n} {k}" for k, n in skipped.items()) + " lines"
