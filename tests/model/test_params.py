import math

import pytest

from butterfly_mj.cli import main
from butterfly_mj.model.params import (
    ParameterError,
    RobotParams,
    load_params,
    parse_param_overrides,
)


def test_effective_radius_is_derived_with_the_minus_sign(params):
    # Erratum 1: R = sqrt(R_b^2 - (d/2)^2), the rolling radius of a ball on two edges.
    assert params.effective_radius == pytest.approx(math.sqrt(params.R_b**2 - (params.d / 2) ** 2))
    assert not params.effective_radius_is_overridden
    # A derived radius follows R_b and d; it is not frozen by replace().
    bigger = params.replace(R_b=0.02)
    assert bigger.effective_radius == pytest.approx(math.sqrt(0.02**2 - 0.0125**2))


def test_hollow_shell_inertia_matches_table():
    p = RobotParams()
    assert p.J_b == pytest.approx(2.0 / 3.0 * p.m * p.R_b**2, rel=2e-3)


def test_override_is_explicit(params):
    typo = params.replace(effective_radius=params.R_b * params.d / 2)
    assert typo.effective_radius_is_overridden
    assert typo.effective_radius == pytest.approx(params.R_b * params.d / 2)
    assert typo.replace(effective_radius=None).effective_radius == params.effective_radius


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"m": 0.0}, "m"),
        ({"J_b": -1.0}, "J_b"),
        ({"J_p": 0.0}, "J_p"),
        ({"R_b": -0.01}, "R_b"),
        ({"d": 0.0}, "d"),
        ({"g": 0.0}, "g"),
        ({"d": 0.04}, "d"),  # d >= 2 R_b
        ({"rim_delta2": 0.2}, "rim"),  # delta(v) < 0 somewhere
        ({"effective_radius": 0.06}, "effective_radius"),  # offset curve self-intersects
        ({"m": float("nan")}, "m"),
        ({"bogus": 1.0}, "bogus"),
    ],
)
def test_bad_values_name_the_field(params, change, field):
    with pytest.raises(ParameterError, match=rf"^{field}\b"):
        params.replace(**change)


def test_toml_file_and_overrides(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[params]\nm = 0.004\nd = 0.02\n")
    p = load_params(path, {"g": 9.8})
    assert (p.m, p.d, p.g) == (0.004, 0.02, 9.8)
    path.write_text("mass = 1\n")
    with pytest.raises(ParameterError, match="mass"):
        load_params(path)


def test_parse_overrides_rejects_malformed():
    assert parse_param_overrides(["m=0.01"]) == {"m": 0.01}
    for bad in ["m", "m=abc", "x=1", "=1"]:
        with pytest.raises(ParameterError):
            parse_param_overrides([bad])


def test_cli_bad_parameter_exits_2(capsys):
    assert main(["verify", "fixed-ball", "--param", "m=-1"]) == 2
    err = capsys.readouterr().err
    assert "m: must be positive" in err
    assert "Traceback" not in err
