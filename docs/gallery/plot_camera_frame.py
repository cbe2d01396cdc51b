"""
The camera frame and its detection
==================================

Render the vision camera offscreen (EGL, Mesa on the CPU) with the ball on the orbit, find
the ball as the closed loop does (OpenCV: colour window, edge points, a circle fit), and
compare the ball angle the camera sees with MuJoCo's own.
"""

import math

import matplotlib.pyplot as plt
import numpy as np

import butterfly_mj as bmj
from butterfly_mj.mujoco.camera import BallCamera, phi_in_plate_frame

params = bmj.robot("report")
orbit = bmj.plan(params, "designed")
sim = bmj.mujoco_model(params)
state = orbit.state(np.array(orbit.phi0 + 1.0))  # a point on the orbit
sim.set_state(state)

camera = BallCamera(sim.model, width=640, height=480)
rgb = camera.image(sim.data)
found = camera.locate(rgb)
phi_seen = phi_in_plate_frame(float(state[0]), found.x, found.y, float(state[1]))
print(
    f"phi: MuJoCo {state[1]:.5f} rad, camera {phi_seen:.5f} rad, "
    f"error {math.remainder(phi_seen - state[1], 2 * math.pi):+.1e} rad"
)
camera.close()

fig, ax = plt.subplots(figsize=(7, 5.4), layout="constrained")
ax.imshow(rgb)
ax.add_patch(plt.Circle((found.u, found.v), found.radius_px, fill=False, color="lime", lw=1.5))
ax.plot(*found.points[::5].T, ".", color="cyan", ms=2, label="edge points")
ax.plot(found.u, found.v, "+", color="lime", ms=12, label="fitted centre")
ax.set(title="vision camera, 640 x 480", xticks=[], yticks=[])
ax.legend(loc="lower left")
plt.show()
