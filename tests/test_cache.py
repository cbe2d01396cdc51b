"""The set-up cache: a hit returns what was stored, any changed input or code misses it."""

import pickle

import numpy as np
import pytest

from butterfly_mj import cache
from butterfly_mj.planning.presets import OrbitSpec


@pytest.fixture
def cache_dir(tmp_path):
    cache.configure(tmp_path)
    yield tmp_path
    cache.configure(None)


def _entries(folder, kind):
    return sorted(p.name for p in (folder / kind).glob("*.pkl"))


def test_a_changed_parameter_misses_the_cache(cache_dir, params):
    spec = OrbitSpec("surov2015")
    first = spec.plan(params)
    assert len(_entries(cache_dir, "orbit")) == 1
    again = spec.plan(params)  # a hit: the stored orbit, no new entry
    assert len(_entries(cache_dir, "orbit")) == 1
    assert again.period == first.period
    changed = spec.plan(params.replace(rim_delta2=params.rim_delta2 * 1.01))
    assert len(_entries(cache_dir, "orbit")) == 2  # a miss: planned afresh and stored
    assert changed.period != pytest.approx(first.period, rel=1e-6)
    other_vhc = OrbitSpec("surov2015", a=-0.025).plan(params)
    assert len(_entries(cache_dir, "orbit")) == 3 and other_vhc.period != first.period


def test_a_code_change_misses_and_a_torn_entry_is_recomputed(cache_dir, monkeypatch):
    calls = []

    def compute():
        calls.append(1)
        return np.arange(3)

    cache.cached("probe", {"x": 1}, compute)
    (entry,) = (cache_dir / "probe").glob("*.pkl")
    entry.write_bytes(pickle.dumps(np.arange(3))[:5])  # a torn write
    np.testing.assert_array_equal(cache.cached("probe", {"x": 1}, compute), np.arange(3))
    assert len(calls) == 2
    monkeypatch.setattr(cache, "source_fingerprint", lambda: "edited-source")
    cache.cached("probe", {"x": 1}, compute)
    assert len(calls) == 3 and len(list((cache_dir / "probe").glob("*.pkl"))) == 2


def test_disabled_cache_writes_nothing(tmp_path):
    cache.configure(tmp_path, enabled=False)
    try:
        assert cache.cached("probe", {"x": 2}, lambda: 5) == 5
        assert not any(tmp_path.iterdir())
    finally:
        cache.configure(None)
