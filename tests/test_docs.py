"""The documentation's generated parts against their sources: the CLI reference is each
command's ``--help``, the spec reference names every key the shipped specs use, every API entry
documents its parameters and returns, the cross-reference check tells real names from removed
ones, and the link checker finds broken links (the site itself is built by ``make docs``)."""

import importlib
import importlib.util
import inspect
import re
import tomllib
from pathlib import Path

import pytest

from butterfly_mj.cli import build_parser, main
from butterfly_mj.fields import settings_section
from butterfly_mj.runs.campaign import SPECS_DIR

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


references = _load("references", DOCS / "_ext" / "references.py")
code_references = _load("code_references", DOCS / "_ext" / "code_references.py")
check_links = _load("check_links", DOCS / "check_links.py")


def test_the_cli_reference_is_every_commands_help(monkeypatch, capsys):
    page = references.cli_reference()
    blocks = dict(re.findall(r"## `(butterfly-mj[^`]*)`\n\n```text\n(.*?)\n```", page, re.S))
    paths = [path for path, _ in references.commands(build_parser())]
    assert len(blocks) == len(paths) >= 20
    monkeypatch.setenv("COLUMNS", str(references.COLUMNS))
    for path in paths:
        assert main([*path, "--help"]) == 0
        shown = capsys.readouterr().out.rstrip()
        assert blocks[" ".join(("butterfly-mj", *path))] == shown, path


def test_the_spec_reference_names_every_key_the_shipped_specs_use():
    page = references.spec_reference()
    for path in sorted(SPECS_DIR.glob("*.toml")):
        spec = tomllib.loads(path.read_text())
        keys = set(spec.get("base", {}))
        for axis in spec.get("axes", []):
            keys |= {k for k in axis if k not in ("kind", "n")}
        for key in keys:
            name = re.sub(r"^(scale|param)\..*", r"\1.NAME", key)
            assert f"`{name}`" in page, f"{path.name}: {key} missing from the spec reference"
        assert f"`{path.stem}`" in page


def _api_entries() -> list[str]:
    text = (DOCS / "api.rst").read_text()
    return re.findall(r"^   ((?:butterfly_mj|controllers)\.[\w.]+)$", text, flags=re.M)


def _resolve(dotted: str):
    module, _, name = dotted.rpartition(".")
    return getattr(importlib.import_module(module), name)


def _sections(doc: str) -> dict[str, str]:
    """NumPy-style sections of a docstring: title -> body."""
    parts = re.split(r"^(\w[\w ]*)\n-{3,}\n", doc, flags=re.M)
    return {parts[i].strip(): parts[i + 1] for i in range(1, len(parts) - 1, 2)}


@pytest.mark.parametrize("dotted", _api_entries())
def test_every_api_entry_documents_its_parameters_and_returns(dotted):
    obj = _resolve(dotted)
    # what the page shows: the docstring and the declared settings docs/conf.py appends
    doc = (inspect.getdoc(obj) or "") + (settings_section(obj) if inspect.isclass(obj) else "")
    assert doc.strip(), f"{dotted}: no docstring"
    if inspect.isclass(obj) and issubclass(obj, BaseException):
        return
    target = obj.__init__ if inspect.isclass(obj) else obj
    sections = _sections(doc)
    skipped = (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
    names = [p.name for p in inspect.signature(target).parameters.values()
             if p.name not in ("self", "cls") and not p.name.startswith("_")
             and p.kind not in skipped]  # fmt: skip
    if names:
        body = "".join(sections.get(k, "") for k in ("Parameters", "Other Parameters",
                                                          "Attributes"))  # fmt: skip
        # each unindented line names one or more parameters: "a, b : type" or "a, b"
        heads = [line.split(" :")[0] for line in body.splitlines() if line[:1].strip()]
        flat = {name.strip().lstrip("*") for head in heads for name in head.split(",")}
        missing = [n for n in names if n not in flat]
        assert not missing, f"{dotted}: parameters {missing} not in its Parameters section"
    if not inspect.isclass(obj):
        returns = inspect.signature(obj).return_annotation
        if returns not in (None, "None", inspect.Signature.empty):
            assert "Returns" in sections or "Yields" in sections, f"{dotted}: no Returns"


def test_the_reference_check_accepts_real_names_and_refuses_removed_ones():
    exists = code_references.exists
    for name in ("butterfly_mj.mujoco.files.load_model", "numpy.linalg.solve", "float",
                 "butterfly_mj.mujoco.log.EpisodeLog.t",
                 "controllers.lqr.TransverseLQR"):  # fmt: skip
        assert exists(name), name
    for name in ("butterfly_mj.mujoco.files.load_modle", "controllers.lqr.TransverseLQR.nope",
                 "butterfly_mj.no_such_module"):  # fmt: skip
        assert not exists(name), name


def test_the_link_checker_finds_a_missing_page_and_a_missing_anchor(tmp_path):
    (tmp_path / "index.html").write_text(
        '<a href="a.html#here">ok</a><a href="a.html#gone">anchor</a><a href="b.html">page</a>'
        '<a href="https://example.org/x">external</a><h1 id="top"></h1><a href="#top">self</a>'
    )
    (tmp_path / "a.html").write_text('<section id="here"></section>')
    broken = check_links.broken_links(tmp_path)
    assert len(broken) == 2
    assert any("a.html#gone" in b and "no id" in b for b in broken)
    assert any("b.html" in b and "no such file" in b for b in broken)


def test_the_settings_section_adds_the_undescribed_declared_settings_with_their_help():
    from butterfly_mj.mujoco.episode import EpisodeConfig
    from controllers.smc import SlidingModeController

    section = settings_section(EpisodeConfig)  # no field described in its docstring
    assert section.splitlines()[1:3] == ["Parameters", "----------"]
    assert "duration : float" in section and "``--duration``" in section
    assert "In [0.001, 36000]." in section  # the declared range
    described = settings_section(SlidingModeController)  # its docstring describes them all
    assert described == ""
