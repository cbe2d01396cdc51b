"""Sphinx configuration of the butterfly-mj documentation (``make docs``).

The pages are MyST Markdown; the results tables are included from ``RESULTS.md`` and the MuJoCo
model's README (one source: the tests run their commands); the CLI and campaign-spec references
are generated at build time from the argparse parser and the spec's declarations
(``_ext/references.py``); the gallery's scripts run during the build (sphinx-gallery).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path[:0] = [str(ROOT), str(DOCS / "_ext")]
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MUJOCO_GL", "egl")

import butterfly_mj  # noqa: E402

project = "butterfly-mj"
author = "the butterfly-mj developers"
copyright = "2026, the butterfly-mj developers"
release = version = butterfly_mj.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "references",
    "code_references",
]

templates_path = ["_templates"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "gallery/README.rst", "Thumbs.db", ".DS_Store"]
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

# NumPy-style docstrings (the package's one style), read by napoleon.
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented_params"
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autosummary_generate = True
# Every cross-reference must name a real object: Sphinx links those the site documents, and
# _ext/code_references.py accepts the others that exist in the code (internal modules, NumPy,
# MuJoCo, ...); any other one fails the build (-W).
nitpicky = True
napoleon_use_ivar = True  # dataclass attributes once, as fields of the class

sphinx_gallery_conf = {
    "examples_dirs": str(DOCS / "gallery"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",  # plot_*.py run at build time; others show stored figures
    "download_all_examples": False,
    "remove_config_comments": True,
    "show_memory": False,
    "within_subsection_order": "FileNameSortKey",
    "abort_on_example_error": True,
}

html_theme = "alabaster"
html_title = f"butterfly-mj {version}"
html_theme_options = {"description": "The Butterfly Robot, modelled and validated in MuJoCo"}


def _declared_settings(app, what, name, obj, options, lines):
    """Append the declared settings a dataclass's docstring does not describe (their help,
    default, range and flag: the text of ``--help``) as its parameters."""
    from butterfly_mj.fields import settings_section

    if what == "class":
        lines.extend(settings_section(obj).splitlines())


def setup(app):
    app.connect("autodoc-process-docstring", _declared_settings)
