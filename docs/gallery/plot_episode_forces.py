"""
A MuJoCo episode: the contact force against the Lagrange multiplier
===================================================================

Run 8 s of the closed loop in MuJoCo from the orbit (the controller acts through the plate
motor only) and compare MuJoCo's normal force on the ball, both plates together, with the
constrained model's multiplier on the same states and torques: two independent computations
of F_n. F_n > 0 throughout means the ball never leaves the rims.
"""

import matplotlib.pyplot as plt

import butterfly_mj as bmj
import controllers

params = bmj.robot("report")
orbit = bmj.plan(params, "designed")
gains = controllers.stabilize(orbit, Q=controllers.EPISODE_Q)
summary, log = bmj.episode(params, orbit, gains.controller, start="orbit", duration=8.0)
print(summary["verdict"], "contact drops", summary["contact_drops"])
forces = bmj.contact_forces(log)
mg = params.m * params.g

fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True, layout="constrained")
ax1.plot(forces["t"], forces["Fn"] / mg, label="MuJoCo")
ax1.plot(forces["t"], forces["Fn_multiplier"] / mg, "--", label="Lagrange multiplier")
ax1.set(ylabel="F_n / (m g)")
ax1.legend()
ax2.plot(forces["t"], (forces["Fn"] - forces["Fn_multiplier"]) / mg)
ax2.set(xlabel="t [s]", ylabel="difference / (m g)")
plt.show()
