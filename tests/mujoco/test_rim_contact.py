"""The rim contact in MuJoCo's narrow phase (butterfly_mj.mujoco.rim_contact, _native.c)."""

import json
import math
import os
import subprocess
import sys

import mujoco
import mujoco.rollout
import numpy as np
import pytest

from butterfly_mj.model.params import RobotParams
from butterfly_mj.model.robots import robot_params
from butterfly_mj.model.xp import SCALAR
from butterfly_mj.mujoco import contact, rim_contact
from butterfly_mj.mujoco.files import load_model, packaged_model_dir
from butterfly_mj.mujoco.runtime import ButterflyMujoco

pytestmark = pytest.mark.skipif(
    not rim_contact.installed(), reason="the C extension with the rim narrow phase is not built"
)


def _expected_contacts(params: RobotParams, sim: ButterflyMujoco):
    """The contact geometry of contact.py (Newton to convergence on the rim, the edge corner at
    the plate face z = +-d/2) for the simulation's current state, per plate: (dist, pos,
    normal, tangent), world frame."""
    th, _, cx, cy, _, _ = sim._plate_frame()
    ball = sim.data.qpos[sim.ball_qpos : sim.ball_qpos + 3]
    v = math.atan2(cx, cy)
    v, *_, tx, ty, _ = contact.tangent_pose(params.rim, cx, cy, v, 0.0, SCALAR, iterations=12)
    rx, ry = params.rim.frame(v, xp=SCALAR)[:2]
    c, s = math.cos(th), math.sin(th)
    out = {}
    for side, z in (("front", params.d / 2), ("back", -params.d / 2)):
        corner = np.array([c * rx - s * ry, s * rx + c * ry, z])
        w = corner - ball
        length = np.linalg.norm(w)
        normal = w / length
        dist = length - params.R_b
        pos = ball + normal * (params.R_b + dist / 2)
        out[side] = (dist, pos, normal, np.array([c * tx - s * ty, s * tx + c * ty, 0.0]))
    return out


@pytest.mark.parametrize("robot", ["report", "ntnu"])
def test_the_engine_contact_equals_the_contact_cores_geometry(robot):
    """For states all round the rim (both robots: two-term and five-term rims), the contacts
    MuJoCo reports equal contact.py's closest-point geometry to rounding."""
    params = robot_params(robot)
    sim = ButterflyMujoco.from_params(params)
    assert sim.engine_contact
    rng = np.random.default_rng(3)
    names = {sim.model.geom(g).id: sim.model.geom(g).name for g in range(sim.model.ngeom)}
    for phi in np.linspace(-np.pi, np.pi, 13):
        state = [rng.uniform(-3, 3), phi, rng.uniform(-2, 2), rng.uniform(-2, 2)]
        sim.set_state(state)
        # 1 um into both edges (where gravity does not press the ball on the plates the start
        # only touches them, to rounding)
        xy = sim.data.qpos[sim.ball_qpos : sim.ball_qpos + 2]
        xy *= 1.0 - 1e-6 / np.linalg.norm(xy)
        mujoco.mj_forward(sim.model, sim.data)
        expected = _expected_contacts(params, sim)
        assert sim.data.ncon == 2
        for con in sim.data.contact:
            dist, pos, normal, tangent = expected[names[con.geom[1]].removeprefix("edge_")]
            assert con.geom[0] == sim.ball_geom
            assert con.dist == pytest.approx(dist, abs=1e-15)
            np.testing.assert_allclose(con.pos, pos, atol=1e-15)
            np.testing.assert_allclose(con.frame[:3], normal, atol=1e-12)
            np.testing.assert_allclose(con.frame[3:6], tangent, atol=1e-12)


PLAIN_SPHERE_ON_BOX = """
<mujoco>
  <size nuser_geom="1"/>
  <option timestep="0.002"/>
  <worldbody>
    <geom name="ramp" type="box" size="0.5 0.5 0.05" euler="0.2 0.1 0" user="1"/>
    <geom name="floor" type="box" size="2 2 0.05" pos="0 0 -0.6"/>
    <body pos="0.1 0 0.2"><freejoint/><geom type="sphere" size="0.05"/></body>
  </worldbody>
</mujoco>
"""

_PLAIN_RUN = """
import hashlib, json, sys
{imports}
import mujoco
from butterfly_mj.mujoco import rim_contact
m = mujoco.MjModel.from_xml_string(sys.argv[1])
d = mujoco.MjData(m)
contacts = 0
for _ in range(1500):
    mujoco.mj_step(m, d)
    contacts += d.ncon
print(json.dumps({{"installed": rim_contact.installed(), "contacts": contacts,
                  "qpos": hashlib.sha256(d.qpos.tobytes() + d.qvel.tobytes()).hexdigest()}}))
"""


def _plain_run(imports: str, env: dict) -> dict:
    code = _PLAIN_RUN.format(imports=imports)
    out = subprocess.run(
        [sys.executable, "-c", code, PLAIN_SPHERE_ON_BOX],
        env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return json.loads(out.stdout)


def test_a_plain_sphere_on_box_model_is_unchanged_by_the_package():
    """A sphere rolling down a box ramp onto a box floor steps bit for bit the same with MuJoCo's
    own function (the package switched off) and with the package imported (its function
    installed). The ramp even carries the rim-edge mark: without the rim numeric it is not ours."""
    off = _plain_run("", {**os.environ, "BUTTERFLY_MJ_RIM_CONTACT": "0"})
    on = _plain_run("import butterfly_mj", dict(os.environ))
    assert not off["installed"] and on["installed"]
    assert on["contacts"] > 500  # the ball rolled on the boxes
    assert on == {**off, "installed": True}


def test_import_mujoco_alone_installs_it_through_the_entry_point():
    """In an environment with the package, a plain ``import mujoco`` installs the function."""
    code = (
        "import mujoco; from butterfly_mj.mujoco import rim_contact; print(rim_contact.installed())"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True" and out.stderr == ""


def test_without_the_extension_it_says_so_once_and_runs_on_tangent_boxes(monkeypatch, capsys):
    from butterfly_mj.mujoco import extension

    rim_contact.uninstall()
    told = rim_contact._state["told"]
    try:
        rim_contact._state["told"] = False
        monkeypatch.setattr(extension, "load", lambda: extension.Extension(None, None, "no cc"))
        assert not rim_contact.install() and not rim_contact.install()
        err = capsys.readouterr().err
        assert err.count("no cc") == 1 and "tangent-box path" in err
        sim = ButterflyMujoco.from_params(RobotParams())
        assert not sim.engine_contact  # the package poses the boxes itself
        sim.set_state([0.0, 0.3, 0.0, 0.0])
        for _ in range(2000):
            sim.step(0.0)
            assert sim.data.ncon == 2
    finally:
        monkeypatch.undo()
        rim_contact._state["told"] = told
        assert rim_contact.install()


def _scene():
    model = mujoco.MjModel.from_xml_path(str(packaged_model_dir() / "scene.xml"))
    return model, mujoco.MjData(model)


def _start(model, data, state):
    """A start of the packaged scene from a generalized state, set by the package."""
    sim = ButterflyMujoco(RobotParams(), model)
    sim.set_state(state)
    mujoco.mj_copyData(data, model, sim.data)


def test_nstep_equals_a_step_loop_bit_for_bit_and_keeps_contact():
    model, a = _scene()
    b = mujoco.MjData(model)
    _start(model, a, [0.0, 0.3, 0.0, 0.0])
    mujoco.mj_copyData(b, model, a)
    for _ in range(2000):
        mujoco.mj_step(model, a)
        assert a.ncon == 2
    mujoco.mj_step(model, b, nstep=2000)
    np.testing.assert_array_equal(a.qpos, b.qpos)
    np.testing.assert_array_equal(a.qvel, b.qvel)


def test_rollout_in_threads_gives_the_step_loops_states():
    model, data = _scene()
    starts = []
    for phi in (0.3, -0.4, 1.0):
        _start(model, data, [0.0, phi, 0.5, 0.0])
        state = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
        mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        starts.append(state)
    starts = np.array(starts)
    datas = [mujoco.MjData(model) for _ in range(2)]
    states, _ = mujoco.rollout.rollout(model, datas, starts, nstep=800)
    for start, rolled in zip(starts, states, strict=True):
        data = mujoco.MjData(model)  # no solver warm start, as rollout's threads begin
        mujoco.mj_setState(model, data, start, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        for k in range(800):
            mujoco.mj_step(model, data)
            if k % 200 == 199:
                full = np.empty_like(start)
                mujoco.mj_getState(model, data, full, mujoco.mjtState.mjSTATE_FULLPHYSICS)
                np.testing.assert_array_equal(rolled[k], full)
        assert data.ncon == 2


def test_the_shipped_model_describes_its_own_rim():
    """The numeric the C function reads is the parameters' rim, to the last bit."""
    params = RobotParams()
    model = load_model(params)
    data = model.numeric("butterfly_rim").data
    n = int(data[1])
    assert data[0] == params.rim.c0 and data.size == 2 + 2 * n
    assert tuple(data[2 : 2 + n]) == tuple(params.rim.cos) + (0.0,) * (n - len(params.rim.cos))
    assert rim_contact.marks_rim_edges(model)
    assert not rim_contact.marks_rim_edges(rim_contact.use_tangent_boxes(load_model(params)))
