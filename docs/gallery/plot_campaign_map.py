"""
A small campaign: which blows the controller survives
=====================================================

A campaign is many closed-loop MuJoCo episodes from a TOML spec. This one hits the ball once,
half a second into a 3 s episode on the designed orbit, with every combination of 7 impulse
sizes and 8 directions (56 episodes, batched), and maps how each episode ended: attracted back
to the orbit, not yet converged, or the ball slipped or left the rims. ``butterfly-mj campaign
run`` runs the same spec, in chunks on worker processes or a Dask cluster, and ``campaign
report`` draws its survival figures.
"""

import matplotlib.pyplot as plt
import numpy as np

from butterfly_mj.runs.campaign import spec_from_text
from butterfly_mj.runs.campaign_run import run_in_memory
from controllers.choice import design_for_spec

SPEC = """
[campaign]
name = "blows"
seed = 3
chunk_size = 64

[base]
vhc = "designed"
Q = "1,1,10"
duration = 3.0
start = "orbit"

[[axes]]
kind = "grid"
"impulse.ball" = [0.0, 0.00025, 0.0005, 0.00075, 0.001, 0.00125, 0.0015]
"impulse.ball_angle" = [0.0, 0.785, 1.571, 2.356, 3.142, 3.927, 4.712, 5.498]
"impulse.time" = [0.5]
"""

spec = spec_from_text(SPEC, "blows")
columns = run_in_memory(spec, design_for_spec(spec), workers=1)
size, angle = columns["impulse.ball"], columns["impulse.ball_angle"]
verdicts = columns["verdict"].astype(str)
names, counts = np.unique(verdicts, return_counts=True)
print(", ".join(f"{name} {count}" for name, count in zip(names, counts, strict=True)))

fig, ax = plt.subplots(subplot_kw={"projection": "polar"}, figsize=(5, 5), layout="constrained")
for name, style in (
    ("attracted", "o"),
    ("not_converged", "s"),
    ("slip", "x"),
    ("lost_contact", "^"),
):
    sel = verdicts == name
    if sel.any():
        ax.scatter(angle[sel], size[sel] * 1e3, marker=style, label=name)
ax.set_title("blow to the ball: direction (world) and size [mN s]")
ax.legend(loc="lower left", bbox_to_anchor=(-0.1, -0.1))
plt.show()

# %%
# Blows that press the ball down into the rims (about 270 degrees) are survived at every size
# here; sideways and upward ones beyond about 0.25 mN s make it slip: the friction the contact
# can give grows with the normal force.
