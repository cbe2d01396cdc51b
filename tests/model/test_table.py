import numpy as np

from butterfly_mj.model.table import PeriodicTable


def test_the_float_row_is_the_spline_and_periodic():
    x = np.linspace(0.3, 0.3 + 2.0, 201)
    values = np.column_stack([np.sin(np.pi * (x - 0.3)), np.cos(2 * np.pi * (x - 0.3)), x * 0 + 1])
    table = PeriodicTable(0.3, 2.0, values)
    rng = np.random.default_rng(0)
    for q in rng.uniform(-5, 5, 50):
        row = table.row(float(q))
        assert np.allclose(row, table(np.array(q)), rtol=0, atol=1e-13)
        assert np.allclose(row, table.row(float(q) + 2.0), rtol=0, atol=1e-12)
    # it interpolates its samples
    assert np.allclose(table(x[:-1]), values[:-1], atol=1e-14)


def test_the_array_path_is_scipys_spline_for_any_shape():
    """The Horner evaluation of the pieces equals scipy's own evaluation of the same spline."""
    x = np.linspace(0.0, 1.5, 97)
    values = np.column_stack([np.sin(2 * np.pi * x / 1.5), np.cos(4 * np.pi * x / 1.5) ** 3])
    table = PeriodicTable(-0.2, 1.5, values)
    q = np.random.default_rng(1).uniform(-10, 10, (3, 7))
    got = table(q)
    assert got.shape == (3, 7, 2)
    np.testing.assert_allclose(got, table.spline(np.mod(q + 0.2, 1.5)), rtol=0, atol=1e-14)
    assert table(np.array(0.4)).shape == (2,)
    with_nan = table(np.array([0.4, np.nan, np.inf]))  # a diverged state: NaN, as scipy gives
    assert np.isfinite(with_nan[0]).all() and np.isnan(with_nan[1:]).all()
    np.testing.assert_array_equal(np.isnan(table.spline([0.6, np.nan])), np.isnan(with_nan[:2]))


def test_the_columns_first_lookup_is_the_same_numbers_contiguous():
    """``columns`` (the batched laws' path) is ``table(x).T`` bit for bit, C-contiguous, and
    keeps a diverged state's NaN."""
    x = np.linspace(0.0, 2 * np.pi, 129)
    table = PeriodicTable(0.1, 2 * np.pi, np.column_stack([np.sin(k * x) for k in range(1, 6)]))
    q = np.random.default_rng(2).uniform(-20, 20, 300)
    q[7] = np.nan
    got = table.columns(q)
    assert got.shape == (5, 300) and got.flags.c_contiguous
    np.testing.assert_array_equal(got, table(q).T)
    assert np.isnan(got[:, 7]).all() and np.isfinite(np.delete(got, 7, axis=1)).all()
