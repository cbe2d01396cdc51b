"""Two math namespaces with one interface, so that a formula is written once for both uses.

Hot per-step code of a single simulation runs on Python floats, where numpy's per-call overhead
(about a microsecond) would cost more than the arithmetic; sweeps run the same formulas on arrays
of many simulations. A function written against ``xp`` (``xp.sin``, ``xp.where`` ...) and plain
arithmetic serves both: pass :data:`SCALAR` or :data:`VECTOR`.

>>> import numpy as np
>>> def f(x, xp):
...     return xp.where(x > 0, xp.sqrt(abs(x)), 0.0)
>>> f(4.0, SCALAR), f(np.array([4.0, -1.0]), VECTOR).tolist()
(2.0, [2.0, 0.0])
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

__all__ = ["SCALAR", "VECTOR"]

#: Math for one value at a time (Python floats).
SCALAR = SimpleNamespace(
    sin=math.sin,
    cos=math.cos,
    atan2=math.atan2,
    hypot=math.hypot,
    sqrt=math.sqrt,
    tanh=math.tanh,
    round=round,
    isfinite=math.isfinite,
    where=lambda cond, a, b: a if cond else b,
    clip=lambda x, lo, hi: min(max(x, lo), hi),
)
#: The same operations on numpy arrays (element-wise).
VECTOR = SimpleNamespace(
    sin=np.sin,
    cos=np.cos,
    atan2=np.arctan2,
    hypot=np.hypot,
    sqrt=np.sqrt,
    tanh=np.tanh,
    round=np.round,
    isfinite=np.isfinite,
    where=np.where,
    clip=np.clip,
)
