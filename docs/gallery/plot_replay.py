"""
Replaying a robot log
=====================

``butterfly-mj replay`` reads a robot's log (the NTNU lab's text captures, or a csv), and
from each window's camera reading of the ball predicts phi over a horizon under the measured
plate angle theta(t), as the literature does. Here the log is written from a MuJoCo episode of
the NTNU robot with camera noise added (a stand-in for a lab file), and the analytic replay is
compared with it.
"""

import csv
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import butterfly_mj as bmj
import controllers
from butterfly_mj.sensing.robot_log import read_log
from butterfly_mj.studies.replay import replay

params = bmj.robot("ntnu")
orbit = bmj.plan(params, "ntnu")
gains = controllers.stabilize(orbit, Q=controllers.EPISODE_Q)
_, episode = bmj.episode(params, orbit, gains.controller, start="orbit", duration=6.0)

rng = np.random.default_rng(0)
path = Path(tempfile.mkdtemp()) / "run.csv"
with path.open("w", newline="") as f:
    writer = csv.writer(f)
    writer.writerow(["t", "theta", "phi"])
    for t, x in zip(episode.t[::5], episode.state[::5], strict=True):  # a 200 Hz log
        writer.writerow([f"{t:.4f}", f"{x[0]:.6f}", f"{x[1] + rng.normal(0, 1e-3):.6f}"])

summary = replay(params, read_log(path, "csv"), horizon=0.5)
error = summary["error_vs_horizon"]
print(f"{summary['windows']} windows; median phi error at 0.5 s: {error['median_rad'][-1]:.4f} rad")
trace, tau = summary["trace"], error["tau_s"]
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6), layout="constrained")
ax1.plot(tau, trace["measured_rad"], "k", label="log (camera)")
ax1.plot(tau, trace["predicted_rad"], "--", label="replayed (analytic)")
ax1.set(xlabel=f"time after t0 = {trace['t0_s']:.2f} s [s]", ylabel="phi [rad]", title="one window")
ax1.legend()
ax2.plot(tau, error["median_rad"])
ax2.set(xlabel="horizon [s]", ylabel="median |phi error| [rad]", title="every window")
plt.show()
