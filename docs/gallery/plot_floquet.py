"""
Floquet multipliers of the stabilised orbit
===========================================

Design the periodic transverse LQR for the designed orbit (reference Riccati solver, gains
for the 1 kHz zero-order hold) and draw the Floquet multipliers of the closed transverse
system: inside the unit circle, the orbit is exponentially stable.
"""

import matplotlib.pyplot as plt
import numpy as np

import butterfly_mj as bmj
import controllers

orbit = bmj.plan(bmj.robot("report"), "designed")
gains = controllers.stabilize(orbit)
mu = gains.floquet.multipliers
print(gains.floquet.verdict)

fig, ax = plt.subplots(figsize=(4.5, 4.5), layout="constrained")
circle = np.exp(1j * np.linspace(0, 2 * np.pi, 200))
ax.plot(circle.real, circle.imag, "k", lw=0.8, label="unit circle")
ax.plot(mu.real, mu.imag, "o", label="closed loop")
ax.set(xlabel="Re", ylabel="Im", aspect="equal", title="Floquet multipliers")
ax.legend(loc="upper left")
plt.show()
