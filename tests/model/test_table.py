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
