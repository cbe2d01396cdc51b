"""The package's layers: who may import whom (DESIGN.md's one-way rule), read from the source.

infra (errors, io, cache, fields, outcome) <- model <- planning <- controllers; model <- mujoco
(which never imports planning or controllers); model <- sensing (estimator, camera model); runs
(the closed loop as a user runs it: the episode, campaigns) use model, planning, mujoco and
sensing; studies (the report's) use those and runs; only the cli and the Gymnasium environments
(envs) wire controllers in. Every
import statement counts, at module level or inside a function; no layer and no module is on an
import cycle.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
INFRA = {"errors", "io", "cache", "fields", "outcome", "control"}

#: layer -> the layers it may import (besides itself and the infrastructure)
ALLOWED = {
    "infra": set(),
    "model": set(),
    "planning": {"model"},
    "sensing": {"model"},
    "mujoco": {"model"},
    "controllers": {"model", "planning"},
    "runs": {"model", "planning", "mujoco", "sensing"},
    "studies": {"model", "planning", "mujoco", "sensing", "runs"},
    "cli": {"model", "planning", "mujoco", "sensing", "runs", "studies", "controllers", "face"},
    # the Gymnasium environments: a wing like the cli (they design the gains they reward by)
    "envs": {"model", "planning", "mujoco", "sensing", "runs", "controllers"},
    "face": {"model", "planning", "mujoco", "sensing", "runs", "studies", "api"},
    "api": {"model", "planning", "mujoco", "sensing", "runs", "studies"},
}


def layer_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] == "controllers":
        return "controllers"
    if parts[0] != "butterfly_mj":
        return None
    if len(parts) == 1:
        return "face"
    return "infra" if parts[1] in INFRA else parts[1]


def modules():
    for package in ("butterfly_mj", "controllers"):
        for path in sorted((ROOT / package).rglob("*.py")):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            yield name.removesuffix(".__init__"), path


def imports(path: Path, module: str) -> set[str]:
    found = set()
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative import
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:  # `from pkg import module` imports the module
                found.add(f"{base}.{alias.name}" if is_module(f"{base}.{alias.name}") else base)
    return found


def is_module(name: str) -> bool:
    path = ROOT.joinpath(*name.split("."))
    return path.with_suffix(".py").exists() or (path / "__init__.py").exists()


CASES = [(name, path) for name, path in modules()]


@pytest.mark.parametrize(("module", "path"), CASES, ids=[c[0] for c in CASES])
def test_imports_follow_the_layers(module, path):
    own = layer_of(module)
    assert own in ALLOWED, f"{module}: not in a known layer"
    bad = set()
    for target in imports(path, module):
        other = layer_of(target)
        if other in (None, own, "infra"):
            continue
        if other not in ALLOWED[own]:
            bad.add(target)
    assert not bad, f"{module} ({own}) imports {sorted(bad)}"


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of a directed graph (as a path back to its start), or None."""
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = 2
        path.pop()
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_no_layer_and_no_module_is_on_an_import_cycle():
    assert _cycle({k: set(v) for k, v in ALLOWED.items()}) is None
    names = dict(modules())
    graph = {}
    for module, path in names.items():
        targets = {t for t in imports(path, module) if t in names and t != module}
        # a package's __init__ importing its own submodules is not a cycle of design
        graph[module] = {t for t in targets if not t.startswith(module + ".")}
    assert sum(map(len, graph.values())) > 200  # the graph is read, not empty
    assert _cycle(graph) is None, _cycle(graph)
    assert _cycle({"a": {"b"}, "b": {"a"}}) == ["a", "b", "a"]  # the checker sees one


def test_the_rule_catches_a_violation(tmp_path):
    """The checker itself: an upward import is seen, inside a function too."""
    bad = tmp_path / "m.py"
    bad.write_text("def f():\n    from controllers.lqr import TransverseLQR\n")
    found = imports(bad, "butterfly_mj.mujoco.m")
    assert "controllers.lqr" in found and layer_of("controllers.lqr") not in ALLOWED["mujoco"]
    assert layer_of("butterfly_mj.mujoco.episode") == "mujoco"
    assert layer_of("butterfly_mj.io") == "infra"


def test_no_library_module_selects_a_matplotlib_backend():
    offenders = [
        name
        for name, path in modules()
        if not name.startswith("butterfly_mj.cli") and "matplotlib.use(" in path.read_text()
    ]
    assert offenders == []


def test_the_cli_stays_thin():
    """The command line turns arguments into settings and calls the library: no function of it
    is longer than 80 lines (policy belongs in the library, where it is tested and reusable).
    All of it stays under 40 lines per command, help texts included: the architecture issue's
    bar was 600 lines for the 15 commands it had (argparse types live with the field declarations,
    :mod:`butterfly_mj.fields`; a report publishes itself, :meth:`butterfly_mj.io.Report.publish`),
    and a new capability's commands bring their share."""
    import argparse

    from butterfly_mj.cli import build_parser

    def leaves(parser: argparse.ArgumentParser) -> int:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            return 1
        return sum(leaves(p) for p in dict.fromkeys(subs[0].choices.values()))

    commands = leaves(build_parser())
    assert commands >= 18
    long, lines = [], 0
    for path in sorted((ROOT / "butterfly_mj" / "cli").glob("*.py")):
        lines += len(path.read_text().splitlines())
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if node.end_lineno - node.lineno + 1 > 80:
                    long.append(f"{path.name}:{node.name}")
    assert long == []
    assert lines < 40 * commands


def test_every_benchmark_of_make_bench_imports():
    """`make bench` runs only outside the suites: its modules must at least import against
    today's package (a renamed function would otherwise break it unseen)."""
    import importlib

    run_all = importlib.import_module("benchmarks.run_all")
    assert len(run_all.SECTIONS) >= 7
    for title, func in run_all.SECTIONS:
        assert callable(func), title
