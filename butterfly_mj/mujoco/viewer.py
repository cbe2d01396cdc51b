"""The closed loop in MuJoCo's interactive viewer, in real time.

:func:`run_viewer` opens ``mujoco.viewer.launch_passive`` on a simulation and steps it itself:
each control period it reads the state, asks the controller for the plate torque (held for the
period, as in an episode) and runs the period's physics steps; the scene is synced at about
60 frames a second and the loop sleeps to keep simulated time on wall time. A planned path (the
ball centre's world positions along the orbit) is drawn into the scene as a thin closed line.

Keys (besides the viewer's own): space pauses and resumes the simulation, backspace resets it to
the start state. The viewer's own physics pause does not apply: the physics runs in this loop.
(No text overlay: in MuJoCo 4.2 a passive viewer given ``set_texts`` crashes the interpreter's
exit.)

Opening a window needs a display: :func:`display_problem` says why none can be opened (no
``DISPLAY``, or GLFW cannot initialise on it), so that the command can refuse with one line.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from butterfly_mj.mujoco.runtime import ButterflyMujoco

__all__ = ["display_problem", "run_viewer", "KEY_PAUSE", "KEY_RESET"]

KEY_PAUSE = 32  # GLFW_KEY_SPACE
KEY_RESET = 259  # GLFW_KEY_BACKSPACE
FRAME_S = 1 / 60
PATH_WIDTH = 0.0006  # [m], radius of the drawn path's capsules


def display_problem() -> str:
    """Empty when a viewer window can be opened here, else why not (one sentence)."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        return "no display: DISPLAY is not set (run it on a desktop, or under xvfb-run)"
    try:
        import glfw
    except ImportError as exc:  # the viewer's own dependency
        return f"the viewer needs the glfw package: {exc}"
    # Left initialised: the viewer's thread initialises it again (a no-op) and terminates it at
    # exit; terminating it here first made the interpreter's exit crash (MuJoCo 4.2).
    if not glfw.init():
        return f"GLFW cannot open the display {os.environ.get('DISPLAY', '')!r}"
    return ""


def _draw_path(scene: mujoco.MjvScene, points: NDArray[np.float64]) -> None:
    """The closed polyline ``points`` (n, 3) [m] as capsules in ``scene`` (what fits)."""
    rgba = np.array([0.1, 0.8, 0.3, 0.8], dtype=np.float32)
    n = min(len(points), scene.maxgeom - scene.ngeom)
    for i in range(n):
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3),
                            np.eye(3).ravel(), rgba)  # fmt: skip
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, PATH_WIDTH,
                             points[i], points[(i + 1) % len(points)])  # fmt: skip
        scene.ngeom += 1


def _close_and_wait(viewer, timeout: float = 5.0) -> None:
    """Close the viewer and wait (at most ``timeout`` [s]) for its render thread to end:
    ``close()`` only asks it to, and an interpreter that exits under a rendering thread crashes
    (seen with MuJoCo 4.2 under Xvfb)."""
    viewer.close()
    deadline = time.monotonic() + timeout
    for thread in threading.enumerate():
        if thread.name.endswith("(_launch_internal)"):  # mujoco.viewer's render thread
            thread.join(max(0.0, deadline - time.monotonic()))


def run_viewer(
    sim: ButterflyMujoco,
    controller: Callable[[NDArray[np.float64]], float],
    x0: NDArray[np.float64],
    *,
    control_rate: float = 1000.0,
    path: NDArray[np.float64] | None = None,
    duration: float | None = None,
    launch: Callable[..., Any] | None = None,
) -> dict[str, Any]:
    """Run the closed loop in the passive viewer until it is closed (or ``duration`` [s] of
    simulated time); returns what ran.

    Parameters
    ----------
    sim : ButterflyMujoco
    controller : callable
        ``controller(state (4,)) -> torque`` [N m], held over each control period.
    x0 : (4,) array
        Start state (theta, phi, theta', phi'); backspace returns to it.
    control_rate : float
        Control periods per second [Hz].
    path : (n, 3) array, optional
        World points of the planned path, drawn as a closed line.
    duration : float, optional
        Stop after this much simulated time (for unattended runs).
    launch : callable, optional
        ``launch(model, data, key_callback=...)`` returning the viewer handle (default
        ``mujoco.viewer.launch_passive``; tests pass a stand-in).

    Returns
    -------
    dict
        ``simulated_s``, ``wall_s``, ``frames``, ``resets``, ``steps_without_contact`` (physics
        steps that ended with fewer than 2 ball contacts), ``timestep_s``.
    """
    if launch is None:
        import mujoco.viewer

        launch = mujoco.viewer.launch_passive
    m, d = sim.model, sim.data
    dt = float(m.opt.timestep)
    per_control = max(1, round(1.0 / (control_rate * dt)))
    keys = {"paused": False, "reset": False}

    def on_key(code: int) -> None:
        if code == KEY_PAUSE:
            keys["paused"] = not keys["paused"]
        elif code == KEY_RESET:
            keys["reset"] = True

    sim.set_state(x0)
    frames = resets = without = 0
    simulated = 0.0
    start = time.perf_counter()
    viewer = launch(m, d, key_callback=on_key)
    try:
        if path is not None:
            with viewer.lock():
                _draw_path(viewer.user_scn, np.asarray(path, dtype=float))
        wall_origin, sim_origin = time.perf_counter(), simulated
        while viewer.is_running() and (duration is None or simulated < duration - 1e-9):
            if keys["reset"]:
                keys["reset"] = False
                with viewer.lock():
                    sim.set_state(x0)
                resets += 1
                wall_origin, sim_origin = time.perf_counter(), simulated
            if not keys["paused"]:
                with viewer.lock():
                    frame_end = simulated + FRAME_S
                    while simulated < frame_end - 1e-12:
                        state = sim.get_state()
                        torque = float(controller(state))
                        for _ in range(per_control):
                            sim.step(torque)
                            without += d.ncon < 2
                        simulated += per_control * dt
            else:
                time.sleep(FRAME_S)
                wall_origin, sim_origin = time.perf_counter(), simulated
            viewer.sync()
            frames += 1
            lag = (simulated - sim_origin) - (time.perf_counter() - wall_origin)
            if lag > 0:
                time.sleep(lag)
    finally:  # also on Ctrl-C
        _close_and_wait(viewer)
    return {
        "simulated_s": simulated,
        "wall_s": time.perf_counter() - start,
        "frames": frames,
        "resets": resets,
        "steps_without_contact": int(without),
        "timestep_s": dt,
    }
