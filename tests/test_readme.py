"""The README's and the documentation pages' examples run as written: their Python blocks, and
every `butterfly-mj` command of a `sh` block in the README, in the pages of `docs/` and in
RESULTS.md (where the results tables moved, each with the command that makes it) with the exit
code and the outcome its comment states. Commands the
README times at 20 s or less run in `make test`; the longer ones are marked slow. A long command
that a dedicated test runs as the README writes it (the ``readme_command`` fixture) and checks
against its bars is not run a second time here: :data:`CHECKED_ELSEWHERE`."""

import re
import shlex
from pathlib import Path

import pytest

from butterfly_mj.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _blocks(path: Path) -> list[tuple[str, str]]:
    return re.findall(r"```(\w+)\n(.*?)```", path.read_text(), flags=re.S)


#: The fenced blocks of the README (first) and of the documentation pages.
BLOCKS = [block for page in PAGES for block in _blocks(page)]
#: The blocks whose commands are run: those and RESULTS.md's.
COMMAND_BLOCKS = BLOCKS + _blocks(ROOT / "RESULTS.md")
#: What a comment promises, and what the printed summary must then show.
OUTCOMES = {
    "not_converged": r"verdict\s+not_converged",
    "attracted": r"verdict\s+attracted",
    "converged: true": r"converged\s+True",
    "0 contact drops": r"contact_drops\s+0\b",
    "balanced": r"verdict\s+balanced",
}


#: README commands run, as written, by the dedicated test named (which asserts more).
CHECKED_ELSEWHERE = {
    "validate-mujoco --json renders/vm.json": "studies/test_validate_mujoco.py",
    "episode --sensor camera --start rest --duration 60": "studies/test_camera_loop.py",
    "camera calibrate --json renders/cal.json": "studies/test_camera_loop.py",
    "camera budget --rendered --json renders/budget.json --plot renders/budget": (
        "studies/test_camera_loop.py"
    ),
}


def readme_command(start: str) -> list[str]:
    """The argv (without ``butterfly-mj``) of the one README command that starts with ``start``."""
    found = [c for c in (p.values[0] for p in _commands()) if c[13:].startswith(start)]
    assert len(found) == 1, f"README and RESULTS have {len(found)} commands starting {start!r}"
    return shlex.split(found[0])[1:]


def _commands():
    for lang, body in COMMAND_BLOCKS:
        if lang != "sh":
            continue
        for line in body.splitlines():
            if not line.startswith("butterfly-mj "):
                continue
            command, _, comment = line.partition("#")
            timed = re.search(r"\((\d+(?:\.\d+)?) (s|min)\)", comment)
            assert timed, f"the README gives no time for: {line}"
            seconds = float(timed[1]) * (60 if timed[2] == "min" else 1)
            marks = [pytest.mark.slow] if seconds > 20 else []
            name = command.strip()[13:]
            if name in CHECKED_ELSEWHERE:
                why = f"run as written by tests/{CHECKED_ELSEWHERE[name]}"
                marks = [*marks, pytest.mark.skip(reason=why)]
            yield pytest.param(command.strip(), comment, marks=marks, id=name)


def test_the_python_example_runs(tmp_path, monkeypatch, capsys):
    code = [body for lang, body in _blocks(ROOT / "README.md") if lang == "python"][0]
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("exponentially stable")
    assert out[1] == "attracted 0"
    assert out[2] == "True"


def test_the_stock_mujoco_example_rolls_the_ball(monkeypatch):
    """The README's plain-MuJoCo snippet, run from the repository root: after its nstep the
    ball still touches both plates (MuJoCo alone stepped the rim contact)."""
    (code,) = [body for lang, body in BLOCKS if lang == "python" and "nstep" in body]
    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    names: dict = {}
    exec(compile(code, "README.md", "exec"), names)
    assert names["data"].ncon == 2 and names["data"].time == pytest.approx(1.0)


@pytest.mark.parametrize(("command", "comment"), list(_commands()))
def test_the_readme_commands_do_what_they_say(tmp_path, monkeypatch, capsys, command, comment):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "renders").mkdir()
    argv = shlex.split(command)[1:]
    expected = 2 if "exit 2" in comment else 0
    assert main(argv) == expected, capsys.readouterr().err
    out = capsys.readouterr().out
    for phrase, pattern in OUTCOMES.items():
        if phrase in comment:
            assert re.search(pattern, out), f"{phrase!r} promised, not printed"
            break
    for flag in ("--json", "--log"):
        if expected == 0 and flag in argv:
            target = Path(argv[argv.index(flag) + 1])
            assert target.exists() or target.with_suffix(".npz").exists()


def test_the_gymnasium_example_holds_the_orbit(tmp_path, monkeypatch, capsys):
    """The README's environment block: the LQR as a policy ends attracted, with the smallest
    normal force it prints positive."""
    (code,) = [body for lang, body in BLOCKS if lang == "python" and "gymnasium" in body]
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    verdict, fn_min = capsys.readouterr().out.split()
    assert verdict == "attracted" and float(fn_min) > 0
