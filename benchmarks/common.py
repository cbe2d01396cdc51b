"""Shared timing helper of the benchmarks."""

from __future__ import annotations

import timeit

import numpy as np


def median_seconds(stmt, number: int, repeat: int = 7) -> float:
    """Median over ``repeat`` runs of the mean time of ``number`` calls [s]."""
    return float(np.median(timeit.repeat(stmt, number=number, repeat=repeat)) / number)
