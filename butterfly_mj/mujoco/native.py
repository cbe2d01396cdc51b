"""The physics steps of a control period of one simulation, in Python or (optionally) in C.

A control period of :func:`~butterfly_mj.mujoco.episode.run_episode` is: ``begin()`` poses the
contact boxes (and sets the impedance) for the state the controller read and returns the slip
speed; ``steps()`` runs the period's physics steps, re-posing the boxes before each but the
first, counting the steps without contact, and keeping the first step's contact forces.

:class:`PythonSteps` does it with :mod:`butterfly_mj.mujoco.contact` on floats. :class:`NativeSteps`
drives the C functions of ``_native.c`` (built with the package when a C compiler is there)
through ctypes; they repeat the Python operation for operation, so an episode is bit-identical
either way (a test checks it), about twice as fast. :func:`period_steps` picks the native path
unless the extension is missing, was built against other MuJoCo headers than the MuJoCo
loaded, or ``BUTTERFLY_MJ_NATIVE=0`` is set, and for a ball with rolling resistance.
"""

from __future__ import annotations

import ctypes
import functools

import mujoco
import numpy as np

from butterfly_mj.model.xp import SCALAR
from butterfly_mj.mujoco import contact, extension
from butterfly_mj.mujoco.runtime import ButterflyMujoco

__all__ = ["PythonSteps", "NativeSteps", "BatchPoses", "batch_poses", "period_steps", "available"]

MAX_TERMS = 64


class _Setup(ctypes.Structure):
    _fields_ = [
        ("c0", ctypes.c_double),
        ("nterms", ctypes.c_int),
        ("a", ctypes.c_double * MAX_TERMS),
        ("b", ctypes.c_double * MAX_TERMS),
        ("hinge_qpos", ctypes.c_int),
        ("hinge_dof", ctypes.c_int),
        ("ball_qpos", ctypes.c_int),
        ("ball_dof", ctypes.c_int),
        ("box_body", ctypes.c_int * 2),
        ("nbox", ctypes.c_int),
        ("iterations", ctypes.c_int),
        ("npair", ctypes.c_int),
        ("depth", ctypes.c_double),
        ("radius", ctypes.c_double),
        ("adaptive", ctypes.c_int),
        ("g", ctypes.c_double),
        ("d_high", ctypes.c_double),
        ("d_low", ctypes.c_double),
        ("safety", ctypes.c_double),
        ("actuator", ctypes.c_int),
        ("plate_accel_gain", ctypes.c_double),
        ("geom_front", ctypes.POINTER(ctypes.c_int)),
        ("ball_geom", ctypes.c_int),
    ]


class _State(ctypes.Structure):
    _fields_ = [
        ("vartheta", ctypes.c_double),
        ("tx", ctypes.c_double),
        ("ty", ctypes.c_double),
        ("posed_theta", ctypes.c_double),
        ("without", ctypes.c_int),
    ]


@functools.lru_cache(maxsize=1)
def _library():
    """(the extension, MuJoCo's mj_step) or None."""
    if extension.switched_off("BUTTERFLY_MJ_NATIVE"):
        return None
    ext = extension.load()
    if not ext.usable:
        return None
    lib = ext.lib
    p = ctypes.c_void_p
    lib.butterfly_begin.restype = ctypes.c_double
    lib.butterfly_begin.argtypes = [p, p, p, p]
    lib.butterfly_steps.restype = ctypes.c_int
    lib.butterfly_steps.argtypes = [p, p, p, p, p, ctypes.c_int, ctypes.c_int, ctypes.c_int, p, p]
    lib.butterfly_pose_batch.restype = None
    lib.butterfly_pose_batch.argtypes = [p, p, p, ctypes.c_int, ctypes.c_int]
    if hasattr(lib, "butterfly_read_batch"):  # (an extension built before them lacks these)
        lib.butterfly_read_batch.restype = None
        lib.butterfly_read_batch.argtypes = [p, p, p, ctypes.c_int, p, p, p]
        lib.butterfly_slip_batch.restype = None
        lib.butterfly_slip_batch.argtypes = [p, p, p, ctypes.c_int, p]
    return lib, ctypes.cast(ext.libmujoco.mj_step, p).value


def available() -> bool:
    """True when the native fast path can run."""
    return _library() is not None


def _order(rim) -> int:
    """The highest harmonic of ``rim`` with a nonzero coefficient."""
    return max((k for k, _, _ in rim._terms), default=0)


def _fits(rim) -> bool:
    return _order(rim) <= MAX_TERMS


def _setup_of(sim: ButterflyMujoco) -> tuple[_Setup, np.ndarray]:
    """The C setup of ``sim``'s model (and the array it points into, to keep alive)."""
    rim = sim.rim
    if not _fits(rim):
        raise ValueError("rim: too many terms for the native path")
    s = _Setup()
    s.c0, s.nterms = rim.c0, _order(rim)
    for k, a, b in rim._terms:
        s.a[k - 1], s.b[k - 1] = a, b
    s.hinge_qpos, s.hinge_dof = sim.hinge_qpos, sim.hinge_dof
    s.ball_qpos, s.ball_dof = sim.ball_qpos, sim.ball_dof
    # With the engine's rim contact the boxes stay where the model put them: none to pose.
    posed = () if sim.engine_contact else sim.box_bodies
    s.nbox = len(posed)
    for i, body in enumerate(posed):
        s.box_body[i] = body
    s.iterations = sim.pose_iterations
    s.npair, s.depth, s.radius = sim.model.npair, sim.box_depth, sim.radius
    rule = sim._impedance_rule
    s.adaptive = rule is not None
    if rule is not None:
        s.g, s.d_high, s.d_low, s.safety = rule
    s.actuator, s.plate_accel_gain = sim.actuator, sim.plate_accel_gain
    front = np.ascontiguousarray(sim._geom_front, dtype=np.int32)
    s.geom_front = front.ctypes.data_as(ctypes.POINTER(ctypes.c_int))
    s.ball_geom = sim.ball_geom
    return s, front


class _Batch(ctypes.Structure):
    _fields_ = [
        ("qpos", ctypes.c_void_p),
        ("qvel", ctypes.c_void_p),
        ("ctrl", ctypes.c_void_p),
        ("qpos_stride", ctypes.c_long),
        ("qvel_stride", ctypes.c_long),
        ("ctrl_stride", ctypes.c_long),
        ("body_pos", ctypes.c_void_p),
        ("body_quat", ctypes.c_void_p),
        ("pair_solimp", ctypes.c_void_p),
        ("body_pos_stride", ctypes.c_long),
        ("body_quat_stride", ctypes.c_long),
        ("pair_solimp_stride", ctypes.c_long),
        ("vartheta", ctypes.c_void_p),
        ("tx", ctypes.c_void_p),
        ("ty", ctypes.c_void_p),
        ("posed_theta", ctypes.c_void_p),
    ]


class BatchPoses:
    """The tangent-box poses of a :class:`~butterfly_mj.mujoco.batch.BatchRunner`'s live
    simulations in C (the per-physics-step work that a sweep's few live episodes otherwise pay
    in numpy's per-call overhead). The same C functions as a single simulation's native steps;
    against the numpy path the poses agree to rounding (numpy's ``arctan2`` is not libm's)."""

    def __init__(self, sim: ButterflyMujoco, lib, arrays: dict[str, np.ndarray]) -> None:
        self._lib = lib
        self._setup, self._front = _setup_of(sim)
        self._arrays = arrays  # kept alive: the C struct points into them
        b = _Batch()
        for name in ("qpos", "qvel", "ctrl", "body_pos", "body_quat", "pair_solimp"):
            a = arrays.get(name)
            if a is None:
                continue
            setattr(b, name, a.ctypes.data)
            setattr(b, f"{name}_stride", a.strides[0] // a.itemsize)
        for name in ("vartheta", "tx", "ty", "posed_theta"):
            a = arrays[name]
            if not (a.flags.c_contiguous and a.dtype == np.float64):
                raise ValueError(f"BatchPoses: {name} must be a contiguous float64 array")
            setattr(b, name, a.ctypes.data)
        self._batch = b
        self._args = (ctypes.addressof(self._setup), ctypes.addressof(b))

    def pose(self, ids: np.ndarray, impedance: bool) -> None:
        """Pose the boxes of simulations ``ids`` (int array) for their current states."""
        ids = np.ascontiguousarray(ids, dtype=np.int64)
        self._lib.butterfly_pose_batch(*self._args, ids.ctypes.data, ids.size, int(impedance))

    @property
    def reads(self) -> bool:
        """Whether the states and slip speeds are read in C too."""
        return hasattr(self._lib, "butterfly_read_batch")

    def states(self, ids: np.ndarray, turns: np.ndarray, last_phi: np.ndarray) -> np.ndarray:
        """(n, 4) generalized states of simulations ``ids``, phi unwrapped against
        ``last_phi`` (``turns`` and ``last_phi``, contiguous float64, updated in place)."""
        ids = np.ascontiguousarray(ids, dtype=np.int64)
        out = np.empty((ids.size, 4))
        self._lib.butterfly_read_batch(*self._args, ids.ctypes.data, ids.size, turns.ctypes.data,
                                       last_phi.ctypes.data, out.ctypes.data)  # fmt: skip
        return out

    def slips(self, ids: np.ndarray) -> np.ndarray:
        """(n,) slip speeds [m/s] of simulations ``ids`` along their last posed tangents."""
        ids = np.ascontiguousarray(ids, dtype=np.int64)
        out = np.empty(ids.size)
        self._lib.butterfly_slip_batch(*self._args, ids.ctypes.data, ids.size, out.ctypes.data)
        return out


def batch_poses(sim: ButterflyMujoco, arrays: dict[str, np.ndarray]) -> BatchPoses | None:
    """:class:`BatchPoses` for a batch of ``sim``'s model, or None without the extension."""
    found = _library()
    plain = sim.tangent_boxes and _fits(sim.rim)
    if found is None or not plain:
        return None
    return BatchPoses(sim, found[0], arrays)


class NativeSteps:
    """The native physics steps of one simulation (see the module docstring)."""

    def __init__(self, sim: ButterflyMujoco, lib, step_address: int) -> None:
        self.sim, self._lib, self._step = sim, lib, step_address
        s, self._front = _setup_of(sim)
        self._setup, self._state = s, _State()
        self._force = np.zeros(5)
        self._drops = ctypes.c_int(0)
        self._args = (
            ctypes.addressof(s),
            sim.model._address,
            sim.data._address,
            ctypes.addressof(self._state),
        )

    def load(self) -> None:
        """Take the simulation's contact state (after ``set_state``)."""
        w, sim = self._state, self.sim
        w.vartheta, (w.tx, w.ty), w.posed_theta = sim._vartheta, sim._tangent, sim._posed_theta
        w.without = 0
        self._drops.value = 0

    def store(self) -> None:
        """Give the simulation back its contact state (for its own read-outs)."""
        w, sim = self._state, self.sim
        sim._vartheta, sim._tangent, sim._posed_theta = w.vartheta, (w.tx, w.ty), w.posed_theta

    def begin(self) -> float:
        """Pose the boxes (and the impedance) for the current state; the slip speed [m/s]."""
        return self._lib.butterfly_begin(*self._args)

    def steps(self, n: int, step0: int, rule, forces: bool) -> tuple[int, int]:
        """Run ``n`` physics steps from physics step ``step0`` under the end ``rule``
        (:class:`~butterfly_mj.mujoco.termination.Termination`); (longest run without contact,
        drops so far). With ``forces`` the first step's contact forces are in :attr:`force`."""
        setup, model, data, state = self._args
        force = self._force.ctypes.data if forces else None
        longest = self._lib.butterfly_steps(
            setup, model, data, state, self._step, n, step0, rule.settle_steps, force,
            ctypes.addressof(self._drops),
        )  # fmt: skip
        return longest, self._drops.value

    @property
    def without(self) -> int:
        return self._state.without

    @property
    def force(self) -> tuple[float, float, float, float, int]:
        fn0, fn1, fs0, fs1, count = self._force.tolist()
        return fn0, fn1, fs0, fs1, int(count)


class PythonSteps:
    """The physics steps of a control period in Python (the reference; see the module
    docstring). Same interface as :class:`NativeSteps`."""

    def __init__(self, sim: ButterflyMujoco) -> None:
        self.sim = sim
        self.without = 0
        self.force: tuple[float, float, float, float, int] = (0.0, 0.0, 0.0, 0.0, 0)
        self._drops = 0
        self._spin = sim.ball.quat, sim.ball.omega

    def load(self) -> None:
        self.without = self._drops = 0

    def store(self) -> None:
        pass  # the simulation's own attributes are the state

    def begin(self) -> float:
        sim = self.sim
        th, dth, cx, cy, vx, vy = sim._plate_frame()
        sim._pose_boxes(th, dth, cx, cy, vx, vy, True)
        q, v = sim._qpos.tolist(), sim._qvel.tolist()
        tx, ty = sim._tangent
        spin = contact.ball_spin(*q[self._spin[0]], *v[self._spin[1]])
        return contact.slip_speed(vx, vy, tx, ty, spin, dth, sim.radius)

    def steps(self, n: int, step0: int, rule, forces: bool) -> tuple[int, int]:
        sim = self.sim
        m, d = sim.model, sim.data
        floats, pose, plate_frame = sim._floats, sim._pose_boxes, contact.plate_frame
        step, count = mujoco.mj_step, rule.count_without_contact
        without, drops, longest = self.without, self._drops, 0
        # The engine's rim contact needs no posing (but the rolling resistance is applied
        # before every step, with the pose's tangent).
        repose = not sim.engine_contact or sim.rolling_resistance > 0
        for sub in range(n):
            if sub and repose:
                th, dth, px, py, vx, vy = floats()
                pose(th, dth, *plate_frame(th, dth, px, py, vx, vy, SCALAR), False)
            step(m, d)
            if sub == 0 and forces:
                self.force = sim.contact_forces_per_plate()
            without = count(without, d.ncon, step0 + sub)
            drops += without > 0
            longest = max(longest, without)
        self.without, self._drops = without, drops
        return longest, drops


def period_steps(sim: ButterflyMujoco, *, native: bool = True) -> PythonSteps | NativeSteps:
    """The physics steps of ``sim``'s control periods: native when available (and asked)."""
    lib = _library() if native else None
    # The rolling resistance (a torque applied before each step) is in the Python path only.
    plain = sim.tangent_boxes and _fits(sim.rim) and not sim.rolling_resistance
    if lib is None or not plain:
        return PythonSteps(sim)
    return NativeSteps(sim, *lib)
