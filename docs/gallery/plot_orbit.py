"""
The designed orbit: phase portrait and the constraint
=====================================================

Plan the default orbit (the slowest feasible member of the VHC families found by
``butterfly-mj design``) and draw the ball's phase portrait, the plates' angle along the
virtual holonomic constraint theta = Theta(phi), and the normal force the plan promises.
"""

import matplotlib.pyplot as plt
import numpy as np

import butterfly_mj as bmj

params = bmj.robot("report")
orbit = bmj.plan(params, "designed")
phi = orbit.phi0 + np.linspace(0.0, 2 * np.pi, 400)
x = orbit.state(phi)  # (400, 4): theta, phi, theta', phi'
print(f"period {orbit.period:.2f} s, max phi' {x[:, 3].max():.2f} rad/s")

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6), layout="constrained")
ax1.plot(x[:, 1], x[:, 3])
ax1.set(xlabel="phi [rad]", ylabel="phi' [rad/s]", title="the orbit (one period)")
ax2.plot(x[:, 1], x[:, 0] - x[:, 1])
ax2.set(xlabel="phi [rad]", ylabel="theta - phi [rad]", title="the constraint Theta(phi) - phi")
plt.show()
