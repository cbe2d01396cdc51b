"""Session fixtures: parameters, geometry, models, the designed and Surov orbits, a stabilised
controller, the compiled MuJoCo model. (The session's environment is set in the root conftest.)"""

import pytest

from butterfly_mj.model.dynamics import ExcessiveModel, GeneralizedModel
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import RobotParams
from butterfly_mj.planning.presets import orbit_from_preset
from controllers import EPISODE_Q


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


@pytest.fixture(scope="session")
def designed(params):
    """The designed orbit (the package's default)."""
    return orbit_from_preset(params, "designed")


@pytest.fixture(scope="session")
def surov(params):
    """Surov et al.'s orbit (eq. 3.10, a = -0.03, phidot0 = 0.975)."""
    return orbit_from_preset(params, "surov2015")


@pytest.fixture(scope="session")
def designed_stabilization(designed):
    """The reference-Riccati stabilisation of the designed orbit with the episode weights."""
    from controllers.synthesis import stabilize

    return stabilize(designed, Q=EPISODE_Q)


@pytest.fixture(scope="session")
def controller(designed_stabilization):
    """The transverse-LQR controller of the designed orbit (Q = 1, 1, 10)."""
    return designed_stabilization.controller


@pytest.fixture(scope="session")
def mj_model(params):
    """The compiled MuJoCo model of the default parameters."""
    from butterfly_mj.mujoco.files import load_model

    return load_model(params)


@pytest.fixture(scope="session")
def readme_command():
    """``readme_command(start)``: the README's command starting with ``start``, as argv."""
    import importlib.util
    from pathlib import Path

    # tests/ is not a package (pytest's importlib mode): load the README module by its path.
    spec = importlib.util.spec_from_file_location(
        "readme", Path(__file__).with_name("test_readme.py")
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.readme_command
