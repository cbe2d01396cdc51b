"""Sphinx extension: a docstring's cross-reference must name something that exists.

The site documents the public API, while the docstrings also point into the package's internal
modules (``:func:`~butterfly_mj.mujoco.files.load_model```), to NumPy, SciPy or MuJoCo. With
``nitpicky`` every reference Sphinx cannot link is reported; this handler of
``missing-reference`` accepts those that name a real object (importable, or an attribute,
dataclass field or annotation of one; tried as written, then relative to the module and class
the reference was written in) and renders them as plain code, and lets Sphinx warn about the
rest, which with ``-W`` fails the build. A docstring that names a function that was renamed or
removed therefore breaks ``make docs``.

Type prose in parameter fields (``ndarray``, ``optional``, ``shape (n, 4)``, ``{"orbit",
"rest"}``) becomes ``py:class`` references too: a ``py:class`` target that is not a dotted
identifier, or is one lowercase word, is prose and accepted.
"""

from __future__ import annotations

import builtins
import importlib
import re
from typing import Any

_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
_ALIASES = {"np": "numpy", "npt": "numpy.typing", "mj": "mujoco", "gym": "gymnasium"}
_cache: dict[str, bool] = {}


_FIELD = object()  # a dataclass field or an annotated attribute: nothing to descend into
_MISSING = object()


def _has(obj: Any, name: str) -> Any:
    """The attribute ``name`` of ``obj`` (which may be None), :data:`_FIELD` for a dataclass
    field or an annotation of the class or a base, else :data:`_MISSING`."""
    try:
        return getattr(obj, name)
    except AttributeError:
        pass
    for owner in getattr(obj, "__mro__", (obj,)):
        for table in ("__dataclass_fields__", "__annotations__"):
            if name in (getattr(owner, table, None) or {}):
                return _FIELD
    return _MISSING


def exists(dotted: str) -> bool:
    """Whether ``dotted`` names an importable module or an attribute chain below one."""
    if dotted in _cache:
        return _cache[dotted]
    parts = dotted.split(".")
    parts[0] = _ALIASES.get(parts[0], parts[0])
    found = False
    if len(parts) == 1 and hasattr(builtins, parts[0]):
        found = True
    for cut in range(len(parts), 0, -1):
        if found:
            break
        try:
            obj: Any = importlib.import_module(".".join(parts[:cut]))
        except Exception:  # not a module (or not importable here): a shorter prefix
            continue
        for name in parts[cut:]:
            obj = _MISSING if obj is _FIELD else _has(obj, name)
            if obj is _MISSING:
                break
        found = obj is not _MISSING
        break
    _cache[dotted] = found
    return found


def _candidates(target: str, module: str | None, cls: str | None) -> list[str]:
    """Where ``target`` may live: as written, in the class and module it was written in, and
    in any loaded module of the package that has the name (an autosummary table carries no
    module; a type annotation is written in its own module's namespace)."""
    import sys

    target = target.lstrip("~.")
    out = [target]
    if module:
        if cls:
            out.append(f"{module}.{cls}.{target}")
        out.append(f"{module}.{target}")
    head = target.split(".")[0]
    out += [f"{name}.{target}" for name, mod in list(sys.modules.items())
            if name.split(".")[0] in ("butterfly_mj", "controllers", "gymnasium")
            and head in vars(mod)]  # fmt: skip
    return out


def missing_reference(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    role = node.get("reftype")
    if role in ("class", "obj") and (not _IDENTIFIER.match(target.lstrip("~."))
                                     or re.fullmatch(r"[a-z_]+", target)):  # fmt: skip
        return contnode  # type prose
    for name in _candidates(target, node.get("py:module"), node.get("py:class")):
        if exists(name):
            return contnode  # a real object the site does not host: plain code, no link
    return None  # Sphinx warns (nitpicky): the name does not exist


def setup(app):
    app.connect("missing-reference", missing_reference, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
