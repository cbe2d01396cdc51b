import filecmp
import math

import mujoco
import numpy as np
import pytest

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.params import RobotParams
from butterfly_mj.mujoco import mjcf, rim_contact
from butterfly_mj.mujoco.files import (
    MujocoModelError,
    compile_scene,
    load_model,
    model_folder,
    packaged_model_dir,
)
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.mujoco.settings import ContactSettings


def test_checked_in_model_equals_generator_output(params, tmp_path):
    out = mjcf.write_model(params, tmp_path / "butterfly_robot")
    files = ["scene.xml", "butterfly_robot.xml", "README.md", "assets/plate.stl"]
    for name in files:
        assert filecmp.cmp(out / name, packaged_model_dir() / name, shallow=False), name


def test_a_generated_variant_is_cached_once_and_checked(params, tmp_path):
    changed = params.replace(m=0.0031)
    with model_folder(changed) as first:
        stamp = (first / "butterfly_robot.xml").stat().st_mtime_ns
    with model_folder(changed) as again:  # reused, not regenerated
        assert again == first and (again / "butterfly_robot.xml").stat().st_mtime_ns == stamp
    (first / "butterfly_robot.xml").write_text("<mujoco/>")  # damaged: the hash check fails
    model = load_model(changed)
    assert model.body_mass[model.body("ball").id] == pytest.approx(0.0031)
    with model_folder(params.replace(m=0.0032)) as other:
        assert other != first  # another parameter set has its own folder


def test_write_model_never_replaces_a_folder_it_did_not_write(params, tmp_path):
    thesis = tmp_path / "thesis"
    thesis.mkdir()
    (thesis / "chapter1.tex").write_text("months of work")
    with pytest.raises(UserInputError, match="not a model folder"):
        mjcf.write_model(params, thesis)
    assert (thesis / "chapter1.tex").read_text() == "months of work"
    a_file = tmp_path / "notes.txt"
    a_file.write_text("keep me")
    with pytest.raises(UserInputError, match="is a file"):
        mjcf.write_model(params, a_file)
    assert a_file.read_text() == "keep me" and sorted(p.name for p in tmp_path.iterdir()) == [
        "notes.txt",
        "thesis",
    ]
    model_dir = mjcf.write_model(params, tmp_path / "model")  # a folder it wrote: replaced
    assert mjcf.is_model_folder(mjcf.write_model(params.replace(m=0.004), model_dir))


@pytest.mark.parametrize(
    "variant",
    [
        {},
        {"plates_locked": True},
        {"torque_limit": 0.05},
        {"collision": "polygon", "polygon_pieces": 90},
    ],
)
def test_every_scene_compiles_and_steps_without_warnings(params, variant):
    sim = ButterflyMujoco(params, load_model(params, **variant))
    sim.set_state([0.0, 0.3, 0.0, 0.0])
    for _ in range(50):
        sim.step(0.0)
    assert sim.warnings() == 0


def test_model_carries_the_parameters(params):
    m = load_model(params)
    np.testing.assert_allclose(m.opt.gravity, [0, -params.g, 0])
    ball = m.body("ball").id
    assert m.body_mass[ball] == pytest.approx(params.m)
    np.testing.assert_allclose(m.body_inertia[ball], params.J_b)  # hollow shell, explicit
    assert m.body_inertia[m.body("plates").id][2] == pytest.approx(params.J_p)
    np.testing.assert_allclose(m.jnt_axis[m.joint("hinge").id], [0, 0, 1])
    assert m.geom_size[m.geom("ball").id][0] == pytest.approx(params.R_b)
    assert m.opt.timestep == pytest.approx(ContactSettings().timestep)
    assert m.npair == 2 and all(m.pair_dim == 3)


def test_plate_mesh_is_a_closed_solid_of_the_rim_area(params):
    mesh = mjcf.plate_mesh(params, n=4000)
    assert mesh.is_watertight
    # Area of the polar curve: (1/2) int delta^2 = pi (delta0^2 + delta2^2 / 2), independent.
    area = math.pi * (params.rim_delta0**2 + params.rim_delta2**2 / 2)
    assert mesh.volume == pytest.approx(area * mjcf.PLATE_THICKNESS, rel=1e-5)


def test_tangent_box_face_touches_the_rim_at_the_closest_point(params):
    """The box face lies on the rim point nearest the ball centre, found here by brute force
    over a dense sampling of the rim (independent of the Newton solve), tangent to the rim.
    (The tangent-box path: the fallback without the engine's rim contact.)"""
    sim = ButterflyMujoco(params, rim_contact.use_tangent_boxes(load_model(params)))
    assert not sim.engine_contact
    v = np.linspace(-np.pi, np.pi, 400_001)
    points = params.rim.point_derivatives(v, 0)[0]
    for phi in (0.4, -0.3, 0.1, 1.5):
        sim.set_state([0.2, phi, 0.0, 0.0])
        m, d = sim.model, sim.data
        th = 0.2
        ball = d.qpos[sim.ball_qpos : sim.ball_qpos + 2]
        centre = [math.cos(th) * ball[0] + math.sin(th) * ball[1],
                  -math.sin(th) * ball[0] + math.cos(th) * ball[1]]  # fmt: skip
        nearest = int(np.argmin(np.sum((points - centre) ** 2, axis=1)))
        tangent = params.rim.point_derivatives(v[nearest], 1)[1]
        tangent /= np.linalg.norm(tangent)
        normal = np.array([-tangent[1], tangent[0]])
        body = sim.box_bodies[0]
        depth = m.geom_size[sim.box_geoms[0]][1]
        face = m.body_pos[body][:2] + depth * normal
        np.testing.assert_allclose(face, points[nearest], atol=2e-6)  # the sampling's spacing
        angle = 2 * math.atan2(m.body_quat[body][3], m.body_quat[body][0])
        np.testing.assert_allclose([math.cos(angle), math.sin(angle)], tangent, atol=2e-5)
        sim.step(0.0)  # set at its static penetration, the ball is in contact from the start
        assert d.ncon == 2


def test_mujoco_rejection_names_parameters(params, tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><geom type='sphere' size='-1'/></worldbody></mujoco>")
    with pytest.raises(MujocoModelError, match="MuJoCo rejected the model .*'m': 0.003"):
        compile_scene(bad, params)


def test_cli_mjcf_writes_a_loadable_model(tmp_path):
    from butterfly_mj.cli import main

    assert main(["mjcf", "--out", str(tmp_path / "m"), "--param", "m=0.004"]) == 0
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "m" / "scene.xml"))
    assert model.body_mass[model.body("ball").id] == pytest.approx(0.004)
    assert main(["mjcf", "--out", str(tmp_path / "n"), "--param", "R_b=0.01"]) == 2


def test_parameters_are_checked_before_mujoco():
    with pytest.raises(ValueError, match="^d:"):
        RobotParams(d=0.05)
