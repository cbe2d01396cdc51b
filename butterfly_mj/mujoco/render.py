"""Offscreen renderers with the quality a use needs (MuJoCo on the CPU through EGL/Mesa).

MuJoCo fixes multisampling and the shadow-map size when the GL context is made, from the model's
``visual/quality``; shadows are a per-scene flag. Measured for a 640 x 480 frame on the CPU
(BENCHMARKS.md has the current run): MuJoCo's default, a 4096 shadow map with 4x multisampling,
70 ms; the scene's 512 map without multisampling 16 ms, and 0.4 % of its pixels differ by more
than 8 levels from the default's (aliased edges; 0.06 % with multisampling, 33 ms); no shadows
and no multisampling 9 ms (the machine-vision camera).
"""

from __future__ import annotations

import mujoco

__all__ = ["make_renderer"]


def make_renderer(
    model: mujoco.MjModel, width: int, height: int, *, samples: int = 0, shadows: bool = True
) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` of ``width`` x ``height`` px with ``samples``-fold multisampling
    (0: none) and shadows on or off; the model's own settings are left as they were."""
    kept = int(model.vis.quality.offsamples)
    model.vis.quality.offsamples = samples
    try:
        renderer = mujoco.Renderer(model, height, width)
    finally:
        model.vis.quality.offsamples = kept
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
    return renderer
