"""Run a sweep of trials on local worker processes or on Ray, resumably, into a store.

The grid: every (robot, scenario, method, object, task index). Tasks come from a task file
or are sampled with ``BENCH_SEED`` (task k of an object is the same whatever the number of
trials), so two runs of the same command run the same trials; finished trials (by
:func:`dyngrasp.bench.store.trial_id`) are skipped.

Local backend: ``workers`` processes, each running one trial at a time. A trial that
raises is recorded as ``crashed``; one that runs longer than ``wall_limit_s`` seconds of
wall time, or whose worker dies, is recorded as ``wall_limit`` / ``crashed`` and the
worker replaced. A trial that raises DyngraspError (bad input, a missing artifact) is not
a result: the sweep stops with that error and records no row for it. Interrupting the
sweep loses only the trials in flight; a worker whose parent is gone exits quietly.
Each trial is claimed in the store before it runs (:meth:`ResultStore.claim`), so
concurrent sweeps on one database share the work.

A trial may be recorded (:mod:`dyngrasp.sim.recording`): its spec names the file and
which outcomes keep it (:data:`RECORD_WHICH`); the recording is written by the process
that ran the trial (with Ray, on that node's file system). A trial stopped at the wall
limit or whose worker died leaves no recording.

Ray backend: without ``address``, a local Ray instance whose every server listens on the
loopback only (127.0.0.1); a cluster only at an explicit ``address`` (``host:port`` or
``ray://host:port``), checked reachable within :data:`RAY_CONNECT_TIMEOUT_S` first.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import re
import socket
import threading
import time
import traceback
from dataclasses import asdict, dataclass, field, replace
from multiprocessing.connection import wait

from dyngrasp import __version__
from dyngrasp.bench.store import ResultStore, trial_id
from dyngrasp.errors import DyngraspError
from dyngrasp.motions import Task, read_tasks, sample_tasks
from dyngrasp.options import TrialOptions, complete, id_options, trial_values
from dyngrasp.pipeline.result import TrialResult

#: Seed of the tasks of every sweep that has no task file (documented, fixed).
BENCH_SEED = 2021
DEFAULT_WALL_LIMIT_S = 600.0
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
#: Seconds to wait for a Ray cluster's address to accept a TCP connection.
RAY_CONNECT_TIMEOUT_S = 5.0
#: Seconds between a worker's checks that its parent process is still there.
PARENT_CHECK_S = 1.0
_ADDRESS = re.compile(
    r"^(ray://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?):(\d{1,5})$"
)


#: Which trials a sweep's ``--record-dir`` keeps the recording of: the first is the default.
RECORD_WHICH = ("failures", "all")


@dataclass(frozen=True)
class TrialSpec:
    """One trial of a sweep: its id, task (index and line), method and options; and,
    when it is recorded, the recording's file (``record``) and which outcomes keep it
    (``record_which``, one of :data:`RECORD_WHICH`)."""

    tid: str
    task_index: int
    task: dict
    method: str
    options: dict = field(default_factory=dict)
    record: str | None = None
    record_which: str = RECORD_WHICH[0]


def recording_name(spec: TrialSpec) -> str:
    """The file name of ``spec``'s recording: robot, scenario, object, method, task index
    and the start of the trial id."""
    t = spec.task
    return (
        f"{t['robot']}_{t['scenario']}_{t['object']}_{spec.method}_{spec.task_index}_"
        f"{spec.tid[:8]}.dgrec.npz"
    )


def with_recordings(grid: list[TrialSpec], directory: str, which: str) -> list[TrialSpec]:
    """``grid`` with every trial recorded into ``directory`` (:func:`recording_name`),
    kept for the outcomes ``which`` names (:data:`RECORD_WHICH`)."""
    if which not in RECORD_WHICH:
        raise DyngraspError(f"unknown --record-which {which!r}: choose one of {RECORD_WHICH}")
    return [
        replace(s, record=os.path.join(directory, recording_name(s)), record_which=which)
        for s in grid
    ]


def keeps_recording(which: str, result: dict) -> bool:
    """Whether a trial with ``result`` keeps its recording under ``which``."""
    return which == "all" or not result.get("success")


def build_grid(
    robots: list[str],
    scenarios: list[str],
    methods: list[str],
    objects: list[str],
    trials: int,
    options: dict | None = None,
    task_file: str | None = None,
) -> list[TrialSpec]:
    """The trials of a sweep, in a fixed order (task-major, so partial sweeps are balanced).

    ``options`` are trial options by name (absent ones at their defaults); each spec keeps
    :func:`dyngrasp.options.id_options` of them. The ``"task"``-stage ``speed_scale``
    multiplies the sampled tasks' conveyor speeds and ``task_layout`` places their paths
    (the task lines record both, so the trial ids differ from the defaults'); a task
    file's tasks are run as they are.
    """
    recorded = id_options(options or {})
    values = complete(options or {})
    if task_file:
        tasks: list[tuple[int, Task]] = list(enumerate(read_tasks(task_file)))
    else:
        tasks = []
        for r in robots:
            for s in scenarios:
                sampled = sample_tasks(
                    r, s, objects, trials, BENCH_SEED, values["speed_scale"], values["task_layout"]
                )
                tasks += [(i // len(objects), t) for i, t in enumerate(sampled)]
    grid = []
    for index, task in tasks:
        d = task.to_dict()
        for m in methods:
            grid.append(TrialSpec(trial_id(d, m, recorded), index, d, m, recorded))
    return grid


def _failed_result(spec: TrialSpec, reason: str, wall_s: float) -> dict:
    return TrialResult.failed(spec.task, spec.method, reason, wall_s).to_dict()


#: The key of :func:`run_spec`'s answer for a trial that raised DyngraspError.
INPUT_ERROR = "input_error"


def run_spec(spec: TrialSpec) -> dict:
    """Run one trial; an exception becomes a ``crashed`` result (with the error's last
    line), except DyngraspError (bad input, a missing artifact), which is answered as
    ``{INPUT_ERROR: message}``: not a result, never stored. A recorded trial
    (``spec.record``) writes its recording when :func:`keeps_recording` says so (a
    crashed trial's as far as it got); one that cannot be written is an input error."""
    from dyngrasp.pipeline.trial import run_trial

    t0 = time.perf_counter()
    recorder = None
    if spec.record:
        from dyngrasp.sim.recording import TrialRecorder

        recorder = TrialRecorder()
    try:
        opts = TrialOptions(method=spec.method, **trial_values(spec.options))
        watch = [] if recorder is None else [recorder]
        result = run_trial(Task.from_dict(spec.task), opts, observers=watch).to_dict()
    except DyngraspError as e:
        return {INPUT_ERROR: str(e)}
    except Exception as e:  # noqa: BLE001  (a crashed trial is a result, not a sweep failure)
        result = _failed_result(spec, "crashed", time.perf_counter() - t0)
        result["error"] = f"{type(e).__name__}: {e}".splitlines()[0][:300]
        result["traceback_tail"] = traceback.format_exc().splitlines()[-1][:300]
    if recorder is not None and recorder.started and keeps_recording(spec.record_which, result):
        from dyngrasp.sim.recording import save_recording

        rec = recorder.recording(spec.task, spec.method, spec.options, result)
        try:
            save_recording(spec.record, rec)
        except OSError as e:
            return {INPUT_ERROR: f"cannot write the recording {spec.record}: {e.strerror or e}"}
    return result


def _exit_when_orphaned(parent: int) -> None:
    """Exit this process (quietly, code 0) as soon as its parent ``parent`` is gone."""
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_S)
    os._exit(0)


def _worker(conn) -> None:
    """A local worker: runs the trials sent on ``conn`` until None; exits quietly when the
    pipe breaks, the sweep is interrupted or its parent process dies."""
    threading.Thread(target=_exit_when_orphaned, args=(os.getppid(),), daemon=True).start()
    try:
        import dyngrasp.bullet  # noqa: F401  (quiet PyBullet import)

        while True:
            msg = conn.recv()
            if msg is None:
                return
            conn.send(run_spec(TrialSpec(**msg)))
    except (EOFError, OSError, KeyboardInterrupt):
        return


def _input_error(spec: TrialSpec, result: dict) -> None:
    """DyngraspError if ``result`` is :func:`run_spec`'s answer for bad input."""
    if INPUT_ERROR in result:
        raise DyngraspError(f"{result[INPUT_ERROR]} (trial {spec.tid}; no row recorded)")


@dataclass
class SweepStats:
    """What a sweep ran and where its time went. ``wall_s``: the sweep's wall time (s);
    ``sim_s``: simulated time summed over the trials run; ``trial_wall_s`` and
    ``parts_s``: the trials' wall time, in all and by part (``timing_s`` of the result
    rows), summed over trials; ``workers``: how many ran at once; ``claimed_elsewhere``:
    trials left to another sweep running on the same database."""

    total: int
    skipped: int
    workers: int = 1
    ran: int = 0
    claimed_elsewhere: int = 0
    wall_s: float = 0.0
    sim_s: float = 0.0
    trial_wall_s: float = 0.0
    parts_s: dict[str, float] = field(default_factory=dict)

    def record(self, result: dict) -> None:
        """Count one finished trial's result row."""
        self.ran += 1
        self.sim_s += float(result.get("sim_time_s") or 0.0)
        self.trial_wall_s += float(result.get("wall_s") or 0.0)
        for part, seconds in (result.get("timing_s") or {}).items():
            self.parts_s[part] = self.parts_s.get(part, 0.0) + float(seconds)

    def as_dict(self) -> dict:
        """The stats with the rates: trials/s and simulated/wall over the sweep's wall
        time, and ``outside_trials_s``, the workers' time not inside a trial (process
        start, imports, handing trials over, waiting at the end): ``workers * wall_s``
        less the trials' summed wall time."""
        busy = self.workers * self.wall_s
        return {
            **asdict(self),
            "parts_s": {k: round(v, 3) for k, v in self.parts_s.items()},
            "outside_trials_s": round(max(0.0, busy - self.trial_wall_s), 3) if self.ran else None,
            "trials_per_s": self.ran / self.wall_s if self.wall_s > 0 else None,
            "sim_to_wall": self.sim_s / self.wall_s if self.wall_s > 0 else None,
        }


def _progress(total: int, quiet: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="trial", disable=quiet, dynamic_ncols=True)


def run_local(
    todo: list[TrialSpec],
    store: ResultStore,
    workers: int,
    wall_limit_s: float,
    stats: SweepStats,
    quiet: bool = False,
) -> None:
    # One worker per core: BLAS in each worker stays single-threaded (a multithreaded BLAS
    # made one 100 x 512 by 512 x 512 product take 70 ms instead of 0.4 ms on a busy machine).
    for var in BLAS_THREAD_VARS:
        os.environ.setdefault(var, "1")
    ctx = mp.get_context("spawn")
    pending = list(reversed(todo))
    slots: dict = {}  # conn -> (process, spec, start)
    bar = _progress(len(todo), quiet)

    def start_worker():
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_worker, args=(child,), daemon=True)
        proc.start()
        child.close()
        return parent, proc

    def record(spec: TrialSpec, result: dict) -> None:
        _input_error(spec, result)
        store.add(spec.tid, spec.task_index, result, spec.options)
        stats.record(result)
        bar.update(1)

    idle = [start_worker() for _ in range(min(workers, len(todo)))]
    try:
        while pending or slots:
            while idle and pending:
                spec = pending.pop()
                if not store.claim(spec.tid):
                    stats.claimed_elsewhere += 1
                    bar.update(1)
                    continue
                conn, proc = idle.pop()
                conn.send(asdict(spec))
                slots[conn] = (proc, spec, time.perf_counter())
            if not slots:
                break
            ready = wait(list(slots) + [p.sentinel for p, _, _ in slots.values()], timeout=1.0)
            now = time.perf_counter()
            for conn in list(slots):
                proc, spec, start = slots[conn]
                if conn in ready:
                    try:
                        result = conn.recv()
                    except EOFError:
                        result = None
                    del slots[conn]
                    if result is None:
                        record(spec, _failed_result(spec, "crashed", now - start))
                        proc.kill()
                        idle.append(start_worker())
                    else:
                        record(spec, result)
                        idle.append((conn, proc))
                elif not proc.is_alive() or now - start > wall_limit_s:
                    reason = "wall_limit" if proc.is_alive() else "crashed"
                    proc.kill()
                    del slots[conn]
                    record(spec, _failed_result(spec, reason, now - start))
                    if pending:
                        idle.append(start_worker())
    finally:
        bar.close()
        for conn, proc in idle:
            try:
                conn.send(None)
            except (BrokenPipeError, OSError):
                pass
            proc.join(timeout=5)
        for proc, _, _ in slots.values():
            proc.kill()


def run_ray(
    todo: list[TrialSpec],
    store: ResultStore,
    address: str | None,
    wall_limit_s: float,
    stats: SweepStats,
    quiet: bool = False,
) -> None:
    ray = _import_ray(local=address is None)
    started_here = not ray.is_initialized()
    if started_here:
        _ray_init(ray, address)
    remote = ray.remote(max_retries=0)(run_spec)
    bar = _progress(len(todo), quiet)
    inflight: dict = {}
    try:
        for s in todo:
            if store.claim(s.tid):
                inflight[remote.remote(s)] = (s, time.perf_counter())
            else:
                stats.claimed_elsewhere += 1
                bar.update(1)
        while inflight:
            done, _ = ray.wait(list(inflight), num_returns=1, timeout=1.0)
            now = time.perf_counter()
            for ref in done:
                spec, start = inflight.pop(ref)
                try:
                    result = ray.get(ref)
                except Exception:  # noqa: BLE001  (a lost worker is a crashed trial)
                    result = _failed_result(spec, "crashed", now - start)
                _input_error(spec, result)
                store.add(spec.tid, spec.task_index, result, spec.options)
                stats.record(result)
                bar.update(1)
            for ref, (spec, start) in list(inflight.items()):
                if now - start > wall_limit_s:
                    ray.cancel(ref, force=True)
                    del inflight[ref]
                    failed = _failed_result(spec, "wall_limit", now - start)
                    store.add(spec.tid, spec.task_index, failed, spec.options)
                    stats.record(failed)
                    bar.update(1)
    finally:
        bar.close()
        for ref in inflight:
            ray.cancel(ref, force=True)
        if started_here:
            ray.shutdown()


def check_ray_address(address: str) -> str:
    """``address`` (``host:port`` or ``ray://host:port``) checked: well formed, and
    accepting a TCP connection within :data:`RAY_CONNECT_TIMEOUT_S`; DyngraspError
    otherwise (once: no retry)."""
    m = _ADDRESS.match(address.strip())
    if not m or not 0 < int(m.group(3)) < 65536:
        raise DyngraspError(
            f"--address {address!r} is not a Ray address: give host:port (the head's GCS, "
            "e.g. 10.0.0.5:6379) or ray://host:port (Ray Client)"
        )
    host, port = m.group(2).strip("[]"), int(m.group(3))
    try:
        socket.create_connection((host, port), timeout=RAY_CONNECT_TIMEOUT_S).close()
    except OSError as e:
        raise DyngraspError(
            f"cannot reach a Ray cluster at --address {address}: {e.strerror or e} within "
            f"{RAY_CONNECT_TIMEOUT_S:g} s (start the cluster, or drop --address for a local "
            "instance)"
        ) from None
    return address.strip()


#: Ray's switch (read when ``ray`` is imported) that, off, puts every node address on
#: the loopback, as Ray does on macOS and Windows.
_RAY_CLUSTER_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def _import_ray(local: bool):
    """The ``ray`` module; ``local``: with its node address on the loopback (for this
    process and the Ray processes it starts, which inherit the environment)."""
    if local:
        os.environ[_RAY_CLUSTER_ENV] = "0"
    try:
        import ray
        from ray._private import ray_constants
    except ImportError:
        raise DyngraspError("--backend ray needs Ray: pip install 'dyngrasp[ray]'") from None
    if local:
        ray_constants.ENABLE_RAY_CLUSTER = False  # imported before: the switch was read
    return ray


def _ray_init(ray, address: str | None) -> None:
    """Connect to the cluster at ``address``, or start a local instance on the loopback
    (never one ``RAY_ADDRESS`` names); DyngraspError if the local node is not on
    127.0.0.1."""
    common = {"include_dashboard": False, "log_to_driver": False}
    if address is not None:
        try:
            ray.init(address=address, **common)
        except (ConnectionError, RuntimeError, ValueError) as e:
            raise DyngraspError(
                f"cannot connect to the Ray cluster at --address {address}: "
                f"{str(e).splitlines()[0] if str(e) else type(e).__name__}"
            ) from None
        return
    ray.init(address="local", _node_ip_address="127.0.0.1", **common)
    node_ip = ray.util.get_node_ip_address()
    if node_ip != "127.0.0.1":
        ray.shutdown()
        raise DyngraspError(
            f"the local Ray instance came up on {node_ip}, not 127.0.0.1: refusing to run "
            "trials on a reachable address (start a secured cluster and give --address)"
        )


def _check_one_version(store: ResultStore) -> None:
    """DyngraspError if ``store`` holds rows another version of dyngrasp ran: a resumed
    sweep would skip those trials and mix versions in one table."""
    other = sorted(store.versions() - {__version__})
    if other:
        raise DyngraspError(
            f"{store.path} holds trials run by dyngrasp {', '.join(other)}, and this is "
            f"{__version__}: sweep into a new database (--db NEW.sqlite), or finish this one "
            "with the version that began it"
        )


def run_sweep(
    grid: list[TrialSpec],
    db: str,
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    wall_limit_s: float = DEFAULT_WALL_LIMIT_S,
    quiet: bool = False,
    rerun_failures: bool = False,
) -> dict:
    """Run the unfinished trials of ``grid`` into the store ``db``; returns sweep stats.
    ``rerun_failures``: first forget this grid's ``crashed`` / ``wall_limit`` rows.
    ``address`` (Ray only) is checked (:func:`check_ray_address`) before the store is
    opened."""
    if backend not in ("local", "ray"):
        raise DyngraspError(f"unknown backend {backend!r}: choose local or ray")
    if address is not None:
        if backend != "ray":
            raise DyngraspError("--address names a Ray cluster: give it with --backend ray")
        address = check_ray_address(address)
    store = ResultStore(db)
    try:
        _check_one_version(store)
        if rerun_failures:
            store.forget_sweep_failures(s.tid for s in grid)
        done = store.finished_ids()
        todo = [s for s in grid if s.tid not in done]
        stats = SweepStats(
            total=len(grid),
            skipped=len(grid) - len(todo),
            workers=min(workers, len(todo)) if backend == "local" else 1,
        )
        t0 = time.perf_counter()
        if todo:
            if backend == "local":
                run_local(todo, store, workers, wall_limit_s, stats, quiet)
            else:
                run_ray(todo, store, address, wall_limit_s, stats, quiet)
        stats.wall_s = time.perf_counter() - t0
        out = stats.as_dict()
        out["rows"] = store.count()
        return out
    finally:
        store.close()
