"""Named addresses of the ball's free joint in MuJoCo's ``qpos`` and ``qvel``.

MuJoCo lays a free joint out as position (x, y, z) then the unit quaternion (w, x, y, z) in
``qpos`` (7 numbers), and the linear velocity (world frame) then the angular velocity (body
frame) in ``qvel`` (6 numbers). The runners index the ball through these names, never through
raw offsets.

>>> ball = FreeJoint(qpos=1, dof=1)
>>> ball.y, ball.quat, ball.vy, ball.omega
(2, slice(4, 8, None), 2, slice(4, 7, None))
"""

from __future__ import annotations

import dataclasses

import mujoco

__all__ = ["FreeJoint"]


@dataclasses.dataclass(frozen=True)
class FreeJoint:
    """The ``qpos`` address ``qpos`` and the ``qvel`` address ``dof`` of a free joint, and the
    addresses of its components (integers, or slices for the quaternion and the spin)."""

    qpos: int
    dof: int

    @classmethod
    def of(cls, model: mujoco.MjModel, name: str) -> FreeJoint:
        joint = model.joint(name)
        if int(joint.type[0]) != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"joint {name!r} is not a free joint")
        return cls(int(joint.qposadr[0]), int(joint.dofadr[0]))

    @property
    def x(self) -> int:
        return self.qpos

    @property
    def y(self) -> int:
        return self.qpos + 1

    @property
    def z(self) -> int:
        return self.qpos + 2

    @property
    def quat(self) -> slice:
        return slice(self.qpos + 3, self.qpos + 7)

    @property
    def pose(self) -> slice:
        """Position and quaternion (7)."""
        return slice(self.qpos, self.qpos + 7)

    @property
    def vx(self) -> int:
        return self.dof

    @property
    def vy(self) -> int:
        return self.dof + 1

    @property
    def vz(self) -> int:
        return self.dof + 2

    @property
    def omega(self) -> slice:
        """Angular velocity, body frame (3)."""
        return slice(self.dof + 3, self.dof + 6)

    @property
    def velocity(self) -> slice:
        """Linear then angular velocity (6)."""
        return slice(self.dof, self.dof + 6)
