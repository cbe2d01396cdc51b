"""Build the MuJoCo model of the robot (MuJoCo Menagerie layout) from the parameters.

``write_model(params, out_dir)`` writes::

    out_dir/scene.xml            lights, the vision camera, includes the robot
    out_dir/butterfly_robot.xml  plates on a motor-driven hinge, the ball on a free joint
    out_dir/assets/plate.stl     the figure-eight plate, built with trimesh (visual only)
    out_dir/README.md            how the model is derived and why

Modelling choices (measured alternatives in the generated README):

* MuJoCo collides a mesh by its convex hull, which would fill the concave waists; polygonal
  decompositions make seams that act as tiny impacts. Collision is therefore done with one
  *tangent box* per plate: the only geom of a child body of the plates, moved before every step
  (``body_pos``/``body_quat``, see :mod:`butterfly_mj.mujoco.runtime`) so that its top face is
  tangent to the exact rim at the point closest to the ball. The ball touches the box's edge, which
  is the plate's inner edge corner: exactly two contacts, no seams, and the reactions act on the
  plates' body tree.
* The ball's inertia is set explicitly to the report's J_b (a hollow shell); MuJoCo's default
  sphere would be solid.
* Contacts are explicit pairs with condim 3 (4 or 6 lock the rolling, since the normals tilt out of
  the plane), elliptic cones, friction 1, solref 0.002 1, solimp 0.95 0.99 0.001 (see the
  generated README for why not the stiffer 0.99 0.999 0.0005);
  implicitfast integration at dt = 1 ms.
* World y is up (gravity -y) and the hinge axis is +z, toward the camera, as in the analytic model.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from pathlib import Path

import numpy as np
import trimesh

from butterfly_mj.errors import UserInputError
from butterfly_mj.model import rim
from butterfly_mj.model.params import RobotParams

__all__ = [
    "ModelSettings",
    "DEFAULT_MODEL_DIR",
    "plate_mesh",
    "robot_xml",
    "scene_xml",
    "write_model",
]

DEFAULT_MODEL_DIR = Path(__file__).resolve().parents[2] / "models" / "butterfly_robot"

PLATE_THICKNESS = 0.004  # [m], visual plates and contact boxes
PLATE_MASS = 0.5  # [kg]; only J_p about the hinge enters the planar dynamics
BOX_HALF = (0.01, 0.01)  # tangent box half-sizes along tau and into the plate [m]
RIM_VERTICES = 720


class ModelSettings:
    """Solver and contact settings written into the MJCF (DESIGN.md's measured values)."""

    timestep = 0.001
    solref = "0.002 1"
    solimp = "0.95 0.99 0.001"
    friction = "1 1 0.005 0.0001 0.0001"


def plate_mesh(params: RobotParams, *, n: int = RIM_VERTICES) -> trimesh.Trimesh:
    """The figure-eight plate as a closed triangle mesh in the plate frame [m].

    A fan around the hinge (the rim is star-shaped) for each face, and a quad strip for the edge;
    centred on z = 0 with the plate thickness.
    """
    vt = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    pts = rim.point_derivatives(vt, params.rim_delta0, params.rim_delta2)[0]
    h = PLATE_THICKNESS / 2
    top = np.column_stack([pts, np.full(n, h)])
    bottom = np.column_stack([pts, np.full(n, -h)])
    vertices = np.vstack([top, bottom, [[0, 0, h], [0, 0, -h]]])
    i = np.arange(n)
    j = (i + 1) % n
    ct, cb = 2 * n, 2 * n + 1
    # vartheta runs clockwise seen from +z, so (centre, j, i) is counter-clockwise: normal +z.
    faces = np.vstack(
        [
            np.column_stack([np.full(n, ct), j, i]),
            np.column_stack([np.full(n, cb), i + n, j + n]),
            np.column_stack([i, j, j + n]),
            np.column_stack([i, j + n, i + n]),
        ]
    )
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    if not mesh.is_watertight or mesh.volume <= 0:
        raise UserInputError("rim: the plate mesh is not a closed, outward-oriented solid")
    return mesh


def _f(x: float) -> str:
    return f"{x:.10g}"


def _polygon_boxes(params: RobotParams, pieces: int) -> str:
    """A static decomposition: ``pieces`` boxes per plate, each face on one chord of the rim
    (uniform in vartheta). Kept for comparison with the tangent boxes; see the model README."""
    vt = np.linspace(0.0, 2 * np.pi, pieces + 1)
    pts = rim.point_derivatives(vt, params.rim_delta0, params.rim_delta2)[0]
    z_face = params.d / 2 + PLATE_THICKNESS / 2
    hz = PLATE_THICKNESS / 2
    depth = BOX_HALF[1]
    lines = []
    for k in range(pieces):
        a, b = pts[k], pts[k + 1]
        chord = b - a
        length = float(np.hypot(*chord))
        tx, ty = chord / length
        nx, ny = -ty, tx
        cx, cy = (a + b) / 2 - depth * np.array([nx, ny])
        half = 0.5 * np.arctan2(ty, tx)
        quat = f"{_f(np.cos(half))} 0 0 {_f(np.sin(half))}"
        for side, sign in (("front", 1.0), ("back", -1.0)):
            lines.append(
                f'      <geom name="poly_{side}_{k}" type="box" class="rim_piece"'
                f' size="{_f(length / 2)} {_f(depth)} {_f(hz)}"'
                f' pos="{_f(cx)} {_f(cy)} {_f(sign * z_face)}" quat="{quat}"/>'
            )
    return "\n".join(lines)


def robot_xml(
    params: RobotParams,
    *,
    torque_limit: float | None = None,
    plates_locked: bool = False,
    collision: str = "tangent",
    polygon_pieces: int = 360,
) -> str:
    """MJCF of the robot (plates, hinge, motor, ball, contact geometry, glue weld).

    ``plates_locked`` omits the hinge and the motor: the plates are part of the world, an exact
    lock for the fixed-plate validation (a huge armature instead ruins the solver's conditioning).
    ``collision`` is ``"tangent"`` (two moving tangent boxes, the validated model) or
    ``"polygon"`` (a static decomposition into ``polygon_pieces`` boxes per plate).
    """
    if collision not in ("tangent", "polygon"):
        raise UserInputError(f"collision: expected 'tangent' or 'polygon', got {collision!r}")
    p = params
    R = p.effective_radius
    z_face = p.d / 2 + PLATE_THICKNESS / 2  # plate centre planes
    hx, hy = BOX_HALF
    hz = PLATE_THICKNESS / 2
    rho0 = float(rim.offset_point(0.0, p.rim_delta0, p.rim_delta2, R)[1])
    top = float(rim.point_derivatives(0.0, p.rim_delta0, p.rim_delta2)[0][1])
    limit = (
        f' ctrllimited="true" ctrlrange="{_f(-torque_limit)} {_f(torque_limit)}"'
        if torque_limit
        else ""
    )
    i_plate = _f(p.J_p)
    hinge = "" if plates_locked else '      <joint name="hinge" type="hinge" axis="0 0 1"/>'
    actuator = (
        ""
        if plates_locked
        else "  <actuator>\n"
        f'    <motor name="plate_torque" joint="hinge" gear="1"{limit}/>\n'
        "  </actuator>"
    )
    boxes = []
    for side, sign in (("front", 1.0), ("back", -1.0)):
        boxes.append(
            f'      <body name="contact_{side}" pos="0 {_f(top - hy)} {_f(sign * z_face)}">\n'
            f'        <geom name="edge_{side}" type="box" size="{_f(hx)} {_f(hy)} {_f(hz)}"'
            ' contype="0" conaffinity="0" group="3" rgba="0.9 0.9 0.2 0.5"/>\n'
            "      </body>"
        )
    ball_contact = 'contype="0" conaffinity="0"'
    if collision == "polygon":
        boxes = [_polygon_boxes(p, polygon_pieces)]
        ball_contact = 'contype="1" conaffinity="1" condim="3"' + (
            f' friction="{ModelSettings.friction.split()[0]} 0.005 0.0001"'
            f' solref="{ModelSettings.solref}" solimp="{ModelSettings.solimp}"'
        )
    pairs = "\n".join(
        f'    <pair name="ball_{side}" geom1="ball" geom2="edge_{side}" condim="3"'
        f' friction="{ModelSettings.friction}" solref="{ModelSettings.solref}"'
        f' solimp="{ModelSettings.solimp}"/>'
        for side in ("front", "back")
        if collision == "tangent"
    )
    return f"""<mujoco model="butterfly_robot">
  <!-- Generated by butterfly_mj.mujoco.mjcf from the parameters below; regenerate with
       `butterfly-mj mjcf`. m={_f(p.m)} J_b={_f(p.J_b)} J_p={_f(p.J_p)} R_b={_f(p.R_b)}
       d={_f(p.d)} g={_f(p.g)} rim_delta0={_f(p.rim_delta0)} rim_delta2={_f(p.rim_delta2)}
       effective_radius={_f(R)} -->
  <compiler angle="radian" meshdir="assets" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{_f(ModelSettings.timestep)}" gravity="0 {_f(-p.g)} 0"
          integrator="implicitfast" cone="elliptic"/>

  <default>
    <default class="rim_piece">
      <geom contype="1" conaffinity="1" condim="3" group="3" rgba="0.9 0.9 0.2 0.5"
            friction="1 0.005 0.0001" solref="{ModelSettings.solref}"
            solimp="{ModelSettings.solimp}"/>
    </default>
  </default>

  <asset>
    <mesh name="plate" file="plate.stl"/>
    <material name="plate_front" rgba="0.35 0.55 0.85 0.35"/>
    <material name="plate_back" rgba="0.25 0.4 0.7 1"/>
    <material name="ball" rgba="0.95 0.15 0.1 1"/>
    <material name="axle" rgba="0.3 0.3 0.3 1"/>
  </asset>

  <worldbody>
    <body name="plates">
{hinge}
      <inertial pos="0 0 0" mass="{_f(PLATE_MASS)}" diaginertia="{i_plate} {i_plate} {i_plate}"/>
      <geom name="plate_front_visual" type="mesh" mesh="plate" pos="0 0 {_f(z_face)}"
            material="plate_front" contype="0" conaffinity="0" group="1"/>
      <geom name="plate_back_visual" type="mesh" mesh="plate" pos="0 0 {_f(-z_face)}"
            material="plate_back" contype="0" conaffinity="0" group="1"/>
      <geom name="axle" type="cylinder" size="0.006 {_f(z_face + PLATE_THICKNESS)}"
            material="axle" contype="0" conaffinity="0" group="1"/>
{chr(10).join(boxes)}
    </body>
    <body name="ball" pos="0 {_f(rho0)} 0">
      <freejoint name="ball"/>
      <inertial pos="0 0 0" mass="{_f(p.m)}" diaginertia="{_f(p.J_b)} {_f(p.J_b)} {_f(p.J_b)}"/>
      <geom name="ball" type="sphere" size="{_f(p.R_b)}" material="ball" {ball_contact}/>
    </body>
  </worldbody>

{"  <contact>" + chr(10) + pairs + chr(10) + "  </contact>" if pairs else ""}

  <equality>
    <weld name="glue" body1="plates" body2="ball" active="false"/>
  </equality>

{actuator}
</mujoco>
"""


def scene_xml() -> str:
    """The scene: lights, the fixed vision camera on the hinge axis, and the robot."""
    return """<mujoco model="butterfly_robot scene">
  <include file="butterfly_robot.xml"/>

  <statistic center="0 0 0" extent="0.3"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <worldbody>
    <light name="key" pos="0.3 0.4 1.0" dir="-0.3 -0.4 -1" directional="true"/>
    <!-- The vision camera looks along -z at the hinge: image x = world x, image y = world y. -->
    <camera name="vision" pos="0 0 0.75" xyaxes="1 0 0 0 1 0" fovy="35"/>
    <camera name="oblique" pos="0.35 0.1 0.6" xyaxes="0.87 0 -0.5 0 1 0" fovy="40"/>
  </worldbody>
</mujoco>
"""


def write_model(
    params: RobotParams,
    out_dir: str | Path,
    *,
    torque_limit: float | None = None,
    plates_locked: bool = False,
    collision: str = "tangent",
    polygon_pieces: int = 360,
) -> Path:
    """Write the model folder (atomically: built beside ``out_dir``, then swapped in)."""
    out_dir = Path(out_dir)
    if torque_limit is not None and not (math.isfinite(torque_limit) and torque_limit > 0):
        raise UserInputError(f"torque_limit: must be positive, got {torque_limit!r}")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    tmp.chmod(0o755)
    try:
        (tmp / "assets").mkdir()
        plate_mesh(params).export(tmp / "assets" / "plate.stl", file_type="stl")
        (tmp / "butterfly_robot.xml").write_text(
            robot_xml(
                params,
                torque_limit=torque_limit,
                plates_locked=plates_locked,
                collision=collision,
                polygon_pieces=polygon_pieces,
            )
        )
        (tmp / "scene.xml").write_text(scene_xml())
        readme = Path(__file__).with_name("mjcf_README.md")
        shutil.copyfile(readme, tmp / "README.md")
        if out_dir.exists():
            old = out_dir.with_name(f".{out_dir.name}.old")
            if old.exists():
                shutil.rmtree(old)
            out_dir.rename(old)
            tmp.rename(out_dir)
            shutil.rmtree(old)
        else:
            tmp.rename(out_dir)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return out_dir
