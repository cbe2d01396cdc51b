"""Running a campaign: chunks on local processes or a Dask cluster, results as a Parquet dataset.

The dataset is a folder: ``_manifest.json`` (the spec's text and SHA-256, the chunk count, the
fingerprint of the source code that ran it) and one ``chunk-NNNNN.parquet`` per finished chunk,
each written to a temporary file and renamed, so a killed run leaves whole chunks only.
``resume`` skips the chunks on disk (the manifest's spec digest and source fingerprint must
match). Read it with :func:`read_dataset` or ``pandas.read_parquet(DIR)``.

Every chunk is one :func:`~butterfly_mj.mujoco.sweep.run_sweep` of the episodes of one plant, on
one MuJoCo thread (the engines parallelise over chunks), under the one controller designed on the
nominal robot; the parent process alone writes files.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from butterfly_mj.cache import source_fingerprint
from butterfly_mj.errors import UserInputError
from butterfly_mj.io import Progress, atomic_path
from butterfly_mj.mujoco.episode import check_control_period
from butterfly_mj.mujoco.files import load_model
from butterfly_mj.mujoco.sweep import Perturbation, run_sweep
from butterfly_mj.outcome import METRICS, OutcomeRecorder, reason_code
from butterfly_mj.runs.campaign import (
    ACTUATION_COLUMNS,
    CAMERA_COLUMNS,
    IMPULSE_COLUMNS,
    NOISE_COLUMNS,
    CampaignSpec,
    Chunk,
)

__all__ = [
    "ENGINES",
    "run_chunk",
    "perturbation",
    "run_in_memory",
    "run_campaign",
    "read_dataset",
    "MANIFEST",
]

ENGINES = ("local", "dask")
_MUJOCO_ONLY = (*NOISE_COLUMNS, *ACTUATION_COLUMNS, *IMPULSE_COLUMNS, *CAMERA_COLUMNS,
                "torque_limit")  # fmt: skip
MODELS = ("mujoco", "analytic")
MANIFEST = "_manifest.json"  # a leading _: Parquet readers skip it


def run_chunk(
    spec: CampaignSpec, chunk: Chunk, controller, model: str = "mujoco", plant=None,
    progress: Progress | None = None,
) -> dict[str, np.ndarray]:  # fmt: skip
    """The result columns of one chunk (pure: the same inputs give the same columns anywhere);
    ``model="analytic"``: :func:`_analytic_columns` instead of MuJoCo. ``plant``: the
    simulated robot, when not the spec's (a caller's own parameters, as ``roa --param``).
    ``progress``: called with episode-steps as a batched chunk runs."""
    index = chunk.index
    plant = plant or spec.plant(int(index[0]))
    states = spec.start_states(controller.orbit, index, getattr(controller, "equilibrium", None))
    if model == "analytic":
        return _analytic_columns(spec, chunk, controller, plant, states)
    seeds = spec.seeds(index)
    columns = _head(spec, chunk, states, seeds)
    if spec.sensing == "camera-model":
        columns.update(_camera_columns(spec, chunk, controller, plant, states, seeds))
        return columns
    model = load_model(plant, timestep=spec.timestep())
    result = run_sweep(plant, model, controller, states, spec.config(),
                       batch_size=index.size, nthread=1, progress=progress,
                       perturbation=perturbation(spec, index, seeds))  # fmt: skip
    sweep = result.columns()
    columns.update({name: np.asarray(sweep[name]) for name in METRICS})
    return columns


def perturbation(spec: CampaignSpec, index: np.ndarray, seeds: np.ndarray) -> Perturbation:
    """The batched runner's per-episode perturbation of episodes ``index`` from the spec's
    sensing, actuation and disturbance columns."""
    rows, zero = spec.rows, np.zeros(index.size)

    def column(name: str, default: np.ndarray | None = None) -> np.ndarray | None:
        return rows[name][index] if name in rows else default

    noise = None
    if any(name in rows for name in NOISE_COLUMNS):
        noise = np.column_stack([column(n, zero) for n in NOISE_COLUMNS])
    delay = column("actuation.delay")
    if delay is not None:
        delay = np.round(delay * spec.config().control_rate).astype(np.int64)
    ball = column("impulse.ball")
    if ball is not None:
        angle = column("impulse.ball_angle", zero)
        ball = np.column_stack([ball * np.cos(angle), ball * np.sin(angle)])
    return Perturbation(state_noise=noise, seeds=seeds, torque_limit=column("torque_limit"),
                        delay_periods=delay, torque_quantum=column("actuation.quantum"),
                        ball_impulse=ball, plate_impulse=column("impulse.plates"),
                        impulse_time=column("impulse.time"))  # fmt: skip


def _camera_columns(spec, chunk, controller, plant, states, seeds) -> dict[str, np.ndarray]:
    """The metrics of episodes seen through the camera model, one single episode each (its
    own estimator, designed like the controller on the nominal robot) on the shared loop and
    its :class:`~butterfly_mj.mujoco.termination.Termination`; ``Fn_min_N`` is then the
    logged contact normal force, as ``butterfly-mj episode`` reports it."""
    from butterfly_mj.mujoco.episode import run_episode
    from butterfly_mj.mujoco.runtime import ButterflyMujoco
    from butterfly_mj.runs.episode import SensorSettings, sensing_controller

    config, nominal = spec.config(), spec.nominal()
    sim = ButterflyMujoco(plant, load_model(plant, timestep=spec.timestep()))
    sensor = SensorSettings(sensor="camera-model")
    outcomes = []
    for i, x0, seed in zip(chunk.index.tolist(), states, seeds.tolist(), strict=True):
        camera = spec.camera_model(i, seed)
        wrapped, _ = sensing_controller(nominal, sim, controller, sensor, camera, config)
        outcomes.append(run_episode(sim, wrapped, x0, config).outcome().columns())
    return {name: np.concatenate([o[name] for o in outcomes]) for name in METRICS}


def _head(spec: CampaignSpec, chunk: Chunk, states: np.ndarray, seeds: np.ndarray
          ) -> dict[str, np.ndarray]:  # fmt: skip
    """The columns every result row starts with: episode, chunk, seed, the axes, the start."""
    index = chunk.index
    columns = {"episode": index.astype(np.int64), "chunk": np.full(index.size, chunk.number),
               "seed": seeds}  # fmt: skip
    columns.update({name: values[index] for name, values in spec.rows.items()})
    names = ("theta", "phi", "dtheta", "dphi")
    columns.update({f"start_{k}": states[:, j] for j, k in enumerate(names)})
    return columns


def _analytic_columns(spec, chunk, controller, plant, states) -> dict[str, np.ndarray]:
    """The analytic closed loop with the unilateral rule: the sampled-data loop on the
    generalized model (RK4, the torque held per control period); an episode ends
    ``lost_contact`` where F_n < 0, ``diverged`` on a non-finite state, and else is judged on
    the transverse norm over the last ``judge_window_s`` as in MuJoCo."""
    from butterfly_mj.model.dynamics import GeneralizedModel
    from butterfly_mj.model.sampled_sim import simulate_sampled

    _check_analytic(spec)
    config = spec.config()
    check_control_period(controller, config.control_rate)
    period = 1.0 / config.control_rate
    run = simulate_sampled(GeneralizedModel(plant), controller, states, config.duration,
                           control_period=period, unilateral=True,
                           torque_limit=config.torque_limit)  # fmt: skip
    norm = np.linalg.norm(controller.transverse(run.states), axis=-1)
    recorder = OutcomeRecorder(states.shape[0], converge_tol=config.converge_tol,
                               judge_window_s=config.judge_window_s, end_s=config.duration,
                               control_period=period)  # fmt: skip
    recorder.record(np.arange(states.shape[0]), run.t, norm, fn=run.Fn, torque=run.torque)
    reason = np.where(run.diverged, reason_code("diverged"),
                      np.where(run.lost_contact, reason_code("lost_contact"), 0))  # fmt: skip
    columns = _head(spec, chunk, states, spec.seeds(chunk.index))
    columns.update(recorder.finish(reason, run.end_time_s).columns())
    return columns


def _check_analytic(spec: CampaignSpec) -> None:
    """Refuse, naming them, the columns the analytic loop does not model."""
    mujoco_only = sorted(n for n in spec.rows if n in _MUJOCO_ONLY)
    if spec.sensing != "state":
        mujoco_only.append("the camera model")
    if mujoco_only:
        raise UserInputError(f"--model analytic: the spec's {', '.join(mujoco_only)} are"
                             " MuJoCo's only")  # fmt: skip


#: Where a process's chunks report their episode-steps as they go (None: nowhere): the
#: parent's callback in-process, a queue's ``put`` in a worker of :func:`_results`.
_STEPS: Callable[[int], None] | None = None
#: How long ``--engine dask`` waits for its scheduler [s].
CONNECT_TIMEOUT_S = 10.0


def _worker_init(queue) -> None:
    """A worker's initializer: Ctrl-C is the parent's to handle (it ends the workers), so a
    worker ignores SIGINT rather than die mid-task printing its own traceback (or holding the
    pool's queue lock, which hung the parent's clean-up); reports go to ``queue``."""
    global _STEPS
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _STEPS = queue.put if queue is not None else None


@contextlib.contextmanager
def _workers_ignore_sigint() -> Iterator[None]:
    """SIGINT ignored while worker processes are started here (in the main thread): they
    inherit the disposition (a blocked mask is not inherited by spawned interpreters), so a
    Ctrl-C that reaches the whole process group while they import is this process's alone. The
    window is the pool constructor's, which returns once the processes are started."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _task(args: tuple) -> tuple[int, dict[str, np.ndarray]]:
    spec, chunk, controller, model, *plant = args
    return chunk.number, run_chunk(spec, chunk, controller, model, *plant, progress=_STEPS)


def _chunk_path(out: Path, number: int) -> Path:
    return out / f"chunk-{number:05d}.parquet"


def _prepare(
    out: Path, spec: CampaignSpec, chunks: list[Chunk], resume: bool, model: str
) -> set[int]:
    """Write or check the manifest; the chunk numbers already on disk."""
    manifest = out / MANIFEST
    if manifest.exists():
        old = json.loads(manifest.read_text())
        if not resume:
            raise UserInputError(f"--out {out}: holds a campaign already; --resume it or choose"
                                 " another folder")  # fmt: skip
        if old.get("spec_sha256") != spec.digest:
            raise UserInputError(f"--resume: {out} holds another campaign ({old.get('name')!r},"
                                 " its spec differs)")  # fmt: skip
        if old.get("model", "mujoco") != model:
            raise UserInputError(f"--resume: {out} was run with --model {old.get('model')}")
        if old.get("source") != source_fingerprint():
            raise UserInputError(f"--resume: {out} was run by other code (source fingerprint"
                                 f" {old.get('source')}); its chunks would not match")  # fmt: skip
        return {c.number for c in chunks if _chunk_path(out, c.number).exists()}
    if out.exists() and any(out.iterdir()):
        raise UserInputError(f"--out {out}: not empty and not a campaign folder")
    out.mkdir(parents=True, exist_ok=True)
    data = {"name": spec.name, "spec_sha256": spec.digest, "spec": spec.text, "episodes": spec.size,
            "chunks": len(chunks), "model": model, "source": source_fingerprint()}  # fmt: skip
    with atomic_path(manifest) as tmp:
        tmp.write_text(json.dumps(data, indent=1))
    return set()


def _write_chunk(out: Path, number: int, columns: dict[str, np.ndarray]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({k: pa.array(np.asarray(v).tolist() if k == "verdict" else v)
                      for k, v in columns.items()})  # fmt: skip
    with atomic_path(_chunk_path(out, number)) as tmp:
        pq.write_table(table, tmp)


def _results(engine: str, tasks: list[tuple], workers: int, client=None,
             steps: Callable[[int], None] | None = None) -> Iterator:  # fmt: skip
    """(chunk number, columns) as the chunks finish; ``steps`` (local engine) gets the
    episode-steps of batched chunks while they run."""
    global _STEPS
    if engine == "local" and (workers == 1 or len(tasks) == 1):
        _STEPS = steps
        try:
            yield from map(_task, tasks)
        finally:
            _STEPS = None
    elif engine == "local":
        # spawn: MuJoCo's thread pools do not survive a fork
        context = multiprocessing.get_context("spawn")
        queue = context.SimpleQueue() if steps is not None else None
        drain = None
        if queue is not None:  # the workers' reports, passed on in this process
            drain = threading.Thread(target=_drain, args=(queue, steps), daemon=True)
            drain.start()
        pool = None
        try:
            with _workers_ignore_sigint():
                pool = context.Pool(workers, initializer=_worker_init, initargs=(queue,))
            yield from pool.imap_unordered(_task, tasks)
            if queue is not None:  # every report is in: the workers are idle
                queue.put(None)
                drain.join()
        finally:
            # An interrupted run loses only the chunks in flight. (Its drain thread, a daemon,
            # stays blocked: a killed worker may hold the queue's lock.)
            if pool is not None:
                pool.terminate()
    else:
        from distributed import as_completed

        futures = [client.submit(_task, t, pure=False) for t in tasks]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            with contextlib.suppress(Exception):  # what is left after an interrupt or error
                client.cancel([f for f in futures if not f.done()], force=True)


def _dask_client(scheduler: str | None):
    """The Dask client of ``--engine dask`` (connected before any output is written)."""
    try:
        from distributed import Client
    except ImportError:
        raise UserInputError("--engine dask: install butterfly-mj[cluster]") from None
    return _connect(Client, scheduler)


def _close(client, *, graceful: bool) -> None:
    """Close the client (and a local cluster) after a finished run. After an interrupt or an
    error leave it: Dask's shutdown of a busy cluster can take many seconds and log tracebacks
    from its threads, so ``butterfly-mj`` ends the process instead (its interrupt handling)."""
    if graceful:
        client.close()


def _connect(client_class, scheduler: str | None):
    """A Dask client of ``scheduler`` (None: a local cluster), or a one-line error naming it
    when it cannot be reached within :data:`CONNECT_TIMEOUT_S`."""
    if scheduler is None:
        # A local cluster of threads: a Ctrl-C reaches this process alone (worker processes
        # would get it too, and print their own tracebacks), and MuJoCo steps outside the GIL.
        return client_class(processes=False, timeout=CONNECT_TIMEOUT_S)
    try:
        return client_class(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise UserInputError(
            f"--scheduler {scheduler}: cannot reach the Dask scheduler within"
            f" {CONNECT_TIMEOUT_S:g} s ({type(exc).__name__}: {exc})"
        ) from None


def _drain(queue, steps: Callable[[int], None]) -> None:
    while (n := queue.get()) is not None:
        steps(n)


def run_campaign(
    spec: CampaignSpec,
    controller,
    out: str | Path,
    *,
    engine: str = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    model: str = "mujoco",
    progress: Progress | None = None,
    on_chunk: Callable[[dict[str, np.ndarray]], None] | None = None,
) -> dict[str, Any]:
    """Run (or finish) the campaign ``spec`` into the dataset folder ``out``.

    Parameters
    ----------
    controller
        The vectorised controller designed on the nominal robot (with ``orbit`` and
        ``transverse``), as :func:`~butterfly_mj.mujoco.sweep.run_sweep` takes it.
    model : {"mujoco", "analytic"}
        MuJoCo, or the analytic sampled-data loop with the unilateral contact rule.
    engine : {"local", "dask"}
        Processes on this machine (``workers``, default the CPU count) or the Dask scheduler at
        ``scheduler`` (``None``: a local cluster).
    progress : Progress, optional
        Called with the episodes of each chunk written.
    on_chunk : callable, optional
        Called with each chunk's result columns as it is written (a live verdict count).

    Returns
    -------
    dict
        ``chunks``, ``chunks_run`` (this time), ``chunks_skipped`` (found on disk), ``episodes``.
    """
    if engine not in ENGINES:
        raise UserInputError(f"--engine: one of {', '.join(ENGINES)}, got {engine!r}")
    out = Path(out)
    chunks = spec.chunks()
    if model not in MODELS:
        raise UserInputError(f"--model: one of {', '.join(MODELS)}, got {model!r}")
    if model == "analytic":
        _check_analytic(spec)  # before any work or folder
    client = _dask_client(scheduler) if engine == "dask" else None  # reachable, or refused
    finished = False
    try:
        done = _prepare(out, spec, chunks, resume, model)
        tasks = [(spec, c, controller, model) for c in chunks if c.number not in done]
        workers = workers or os.cpu_count() or 1
        for number, columns in _results(engine, tasks, workers, client):
            _write_chunk(out, number, columns)
            if on_chunk is not None:
                on_chunk(columns)
            if progress is not None:
                progress(len(columns["episode"]))
        finished = True
    finally:
        if client is not None:
            _close(client, graceful=finished)
    return {"chunks": len(chunks), "chunks_run": len(tasks), "chunks_skipped": len(done),
            "episodes": spec.size, "timestep_s": _timestep_of(spec, model)}  # fmt: skip


def _timestep_of(spec: CampaignSpec, model: str) -> float | None:
    """MuJoCo's step of the spec's episodes [s] (None for the analytic model)."""
    if model != "mujoco":
        return None
    from butterfly_mj.mujoco.settings import ContactSettings

    return spec.timestep() or ContactSettings().timestep


def run_in_memory(
    spec: CampaignSpec,
    controller,
    *,
    plant=None,
    workers: int | None = None,
    progress: Progress | None = None,
) -> dict[str, np.ndarray]:
    """The columns of every chunk of ``spec`` (MuJoCo, local engine) on ``plant`` (default
    the spec's), sorted by episode, with no dataset written: what a short campaign such as
    ``butterfly-mj roa`` returns; ``progress`` gets the nominal episode-steps done (the
    episodes' simulated time over the time step) while the chunks run."""
    tasks = [(spec, c, controller, "mujoco", plant) for c in spec.chunks()]
    parts = []
    workers = workers or os.cpu_count() or 1
    for _, columns in _results("local", tasks, workers, steps=progress):
        parts.append(columns)
    joined = {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in parts[0]}
    order = np.argsort(joined["episode"], kind="stable")
    return {k: v[order] for k, v in joined.items()}


def read_dataset(out: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(manifest, columns sorted by episode) of a dataset folder; every chunk must be there."""
    import pyarrow.parquet as pq

    out = Path(out)
    try:
        manifest = json.loads((out / MANIFEST).read_text())
    except (FileNotFoundError, NotADirectoryError, json.JSONDecodeError):
        raise UserInputError(f"DIR {out}: not a campaign folder (no {MANIFEST})") from None
    files = sorted(out.glob("chunk-*.parquet"))
    if len(files) != manifest["chunks"]:
        raise UserInputError(f"DIR {out}: {len(files)} of {manifest['chunks']} chunks finished;"
                             " `campaign run --resume` completes it")  # fmt: skip
    table = pq.read_table(files)
    columns = {name: table.column(name).to_numpy() for name in table.column_names}
    order = np.argsort(columns["episode"], kind="stable")
    return manifest, {k: np.asarray(v)[order] for k, v in columns.items()}
