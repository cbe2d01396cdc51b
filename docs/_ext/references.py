"""Sphinx extension: the reference pages generated from the code at build time.

* ``generated/cli.md``: every ``butterfly-mj`` command's ``--help``, from the argparse parser
  itself (:func:`cli_reference`; at :data:`COLUMNS` columns, so the page equals
  ``COLUMNS=100 butterfly-mj COMMAND --help``);
* ``generated/spec.md``: the campaign spec's keys and columns, from the declarations the spec
  loader checks against (:func:`spec_reference`).

Written when the builder starts, before Sphinx reads the sources; only when the text changed, so
that an unchanged page is not rebuilt.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from collections.abc import Iterator
from pathlib import Path

#: The terminal width the CLI reference is formatted at.
COLUMNS = 100


def commands(
    parser: argparse.ArgumentParser, path: tuple[str, ...] = ()
) -> Iterator[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every parser of the command tree, depth first: (words after ``butterfly-mj``, parser)."""
    yield path, parser
    for action in parser._actions:  # argparse keeps its subcommands only here
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from commands(sub, (*path, name))


def help_text(parser: argparse.ArgumentParser) -> str:
    """``parser.format_help()`` at :data:`COLUMNS` columns (argparse reads ``COLUMNS``)."""
    before = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(COLUMNS)
    try:
        return parser.format_help()
    finally:
        if before is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = before


def cli_reference() -> str:
    """The CLI reference page (MyST Markdown)."""
    from butterfly_mj.cli import build_parser

    lines = [
        "# Command-line reference",
        "",
        "Generated at build time from the `butterfly-mj` argument parser: each block is the",
        f"command's `--help` (at {COLUMNS} columns). Bad input exits 2 with one line naming the",
        "option; Ctrl-C exits 130; `--json FILE` writes the summary atomically.",
        "",
    ]
    for path, parser in commands(build_parser()):
        title = " ".join(("butterfly-mj", *path))
        lines += [f"## `{title}`", "", "```text", help_text(parser).rstrip(), "```", ""]
    return "\n".join(lines)


def spec_reference() -> str:
    """The campaign spec reference page (MyST Markdown), from the spec module's declarations."""
    from butterfly_mj.model.params import SETTABLE_NAMES
    from butterfly_mj.mujoco.episode import EpisodeConfig
    from butterfly_mj.runs import campaign as spec

    def names(values) -> str:
        return ", ".join(f"`{v}`" for v in values)

    episode_fields = [f.name for f in dataclasses.fields(EpisodeConfig)]
    shipped = sorted(p.stem for p in spec.SPECS_DIR.glob("*.toml"))
    rows = [
        ("start", names(spec.START_COLUMNS) + ", `orbit_phi`", "rad, rad/s"),
        ("plant (unknown to the controller)",
         "`scale.NAME` (factor), `param.NAME` (value) for NAME in " + names(SETTABLE_NAMES)
         + ", `rim_cosK`, `rim_sinK`", ""),
        ("sensing noise", names(spec.NOISE_COLUMNS), "rad, rad/s (standard deviation)"),
        ("camera model", names(spec.CAMERA_COLUMNS), "as `CameraModel`"),
        ("actuation", names(spec.ACTUATION_COLUMNS) + ", `torque_limit`", "s, N m"),
        ("disturbances", names(spec.IMPULSE_COLUMNS), "N s, rad, N m s, s"),
    ]  # fmt: skip
    lines = [
        "# Campaign spec reference",
        "",
        "Generated at build time from the declarations `butterfly_mj.runs.campaign` checks a",
        "spec against; the format itself is described in {mod}`butterfly_mj.runs.campaign`.",
        "",
        "## `[base]` keys",
        "",
        "Scenario keys: " + names(spec.BASE_KEYS) + ".",
        "",
        "Episode keys (`EpisodeConfig` fields): " + names(episode_fields) + ".",
        "",
        "`controller`: one of " + names(spec.CONTROLLERS) + ".",
        "",
        "## Axis columns",
        "",
        "| group | columns | units |",
        "| --- | --- | --- |",
        *(f"| {group} | {cols} | {units} |" for group, cols, units in rows),
        "",
        "## Shipped specs",
        "",
        "Run by name (`butterfly-mj campaign run NAME`): " + names(shipped) + ".",
        "",
    ]
    return "\n".join(lines)


def _write_if_changed(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text() != text:
        tmp = path.with_suffix(".tmp")
        tmp.write_text(text)
        tmp.replace(path)


def generate(app) -> None:
    out = Path(app.srcdir) / "generated"
    _write_if_changed(out / "cli.md", cli_reference())
    _write_if_changed(out / "spec.md", spec_reference())


def setup(app):
    app.connect("builder-inited", generate)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
