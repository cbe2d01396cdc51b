"""Shared fixtures: the default parameters and their (cached) geometry and models."""

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

from butterfly_mj.model.dynamics import ExcessiveModel, GeneralizedModel  # noqa: E402
from butterfly_mj.model.geometry import RimGeometry  # noqa: E402
from butterfly_mj.model.params import RobotParams  # noqa: E402


@pytest.fixture(scope="session")
def params() -> RobotParams:
    return RobotParams()


@pytest.fixture(scope="session")
def geometry(params) -> RimGeometry:
    return RimGeometry.from_params(params)


@pytest.fixture(scope="session")
def gen_model(params, geometry) -> GeneralizedModel:
    return GeneralizedModel(params, geometry)


@pytest.fixture(scope="session")
def exc_model(params, geometry) -> ExcessiveModel:
    return ExcessiveModel(params, geometry)
