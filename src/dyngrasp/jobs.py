"""Chunked, checkpointed, resumable offline jobs (the builders' common machinery).

A job is a list of chunks (:class:`Chunk`) and a ``compute(state, args)`` function that
turns one chunk's ``args`` into a dict of arrays. A :class:`Runner` computes the chunks
in this process (``workers`` = 1) or in a pool of ``workers`` processes; either way each
process builds its ``state`` (a simulator, a labeller) once, with ``init(*init_args)``,
and reuses it for every chunk it computes. In this process the chunks run in list order.

With a ``directory`` (a directory under :func:`dyngrasp.files.cache_dir` named by a hash
of the parameters that decide the results, such as :func:`job_dir` makes), every computed
chunk is written there atomically as ``<name>.npz`` as soon as it is done, and a chunk
whose file already loads is not computed again: an interrupted job resumes where it
stopped. Files are read back with ``allow_pickle=False``, so a chunk holds numeric,
boolean or string arrays only.

Worker processes are started with ``spawn``: a fresh interpreter each, which inherits no
PyBullet client, thread or open file of the parent.

Progress goes to a tqdm bar per run (``progress=True``) or to a :class:`ProgressView`
(``dyngrasp build all``'s one view over all its steps); :func:`progress_bar` makes either.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import zipfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from dyngrasp.files import cache_dir

#: A chunk's result: named arrays.
Arrays = dict[str, np.ndarray]
#: ``compute(state, args) -> Arrays``; a module-level function (pickled to the workers).
Compute = Callable[[Any, Any], Arrays]


class Bar(Protocol):
    """What a job reports to: tqdm's ``update(n)`` and ``close()``."""

    def update(self, n: int = 1) -> Any: ...

    def close(self) -> None: ...


class ProgressView(Protocol):
    """A place every bar of several jobs reports to (instead of a tqdm bar each)."""

    def bar(self, desc: str, total: int, initial: int, unit: str) -> Bar:
        """A bar of ``total`` ``unit``s named ``desc``, ``initial`` of them done already."""
        ...


def progress_bar(
    progress: bool | ProgressView, desc: str, total: int, initial: int = 0, unit: str = "it"
) -> Bar | None:
    """A bar for ``progress``: None when False, a tqdm bar when True, else the view's."""
    if progress is False or progress is None:
        return None
    if progress is True:
        from tqdm import tqdm

        return tqdm(total=total, initial=initial, desc=desc, unit=unit)
    return progress.bar(desc, total, initial, unit)


def params_key(params: Mapping[str, Any], length: int = 12, algorithm: str = "sha256") -> str:
    """The first ``length`` hex digits of the ``algorithm`` hash of ``params`` as JSON
    with sorted keys (values: numbers, strings, booleans, None, lists and dicts of them)."""
    blob = json.dumps(params, sort_keys=True).encode()
    return hashlib.new(algorithm, blob).hexdigest()[:length]


def job_dir(
    family: str,
    prefix: str,
    params: Mapping[str, Any],
    length: int = 12,
    algorithm: str = "sha256",
) -> Path:
    """``cache_dir(family) / (prefix + params_key(params, length, algorithm))``, created:
    the checkpoint directory of a job, a new one whenever a parameter changes."""
    return cache_dir(family, prefix + params_key(params, length, algorithm))


def save_npz(path: Path, arrays: Mapping[str, np.ndarray]) -> None:
    """Write ``arrays`` to ``path`` (compressed .npz) via a temporary file and rename, so
    a reader sees the whole file or none. Object arrays (which need pickle) are refused."""
    path = Path(path)
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    for k, v in arrays.items():
        if v.dtype.hasobject:
            raise TypeError(f"array {k!r} of {path.name} has dtype object")
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


def load_npz(path: Path, keys: Sequence[str] | None = None) -> Arrays | None:
    """The arrays of the .npz at ``path`` (only ``keys`` when given), or None when it is
    missing, unreadable or lacks one of ``keys``."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: np.array(z[k]) for k in (z.files if keys is None else keys)}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None


@dataclass(frozen=True)
class Chunk:
    """One unit of a job: ``name`` its file stem in the job's directory, ``args`` what
    ``compute`` gets (picklable), ``size`` its weight on the progress bar (in the run's
    ``unit``: chunks, trials, attempts)."""

    name: str
    args: Any = None
    size: int = 1


def load_chunk(directory: Path, chunk: Chunk) -> Arrays | None:
    """The default loader: ``directory / <name>.npz``, all its arrays."""
    return load_npz(directory / f"{chunk.name}.npz")


@dataclass(frozen=True)
class RunResult:
    """``arrays`` each chunk's result in chunk order; ``computed`` the names of the chunks
    this run computed, in chunk order (the others were loaded from the directory)."""

    arrays: list[Arrays]
    computed: tuple[str, ...]

    @property
    def resumed(self) -> int:
        """Number of chunks loaded instead of computed."""
        return len(self.arrays) - len(self.computed)


_WORKER: dict[str, Any] = {}


def _init_worker(init: Callable[..., Any], init_args: tuple) -> None:
    _WORKER["state"] = init(*init_args)


def _compute_in_worker(compute: Compute, args: Any) -> Arrays:
    return compute(_WORKER["state"], args)


class Runner:
    """Computes chunks with one ``state = init(*init_args)`` per process: in this process
    when ``workers`` is 1, else in a pool of ``workers`` spawned processes. The state and
    the pool are made on the first chunk that needs computing and kept for later
    :meth:`run` calls until :meth:`close` (which calls ``state.close()`` if it has one).
    ``init``, ``init_args`` and ``compute`` must be picklable when ``workers`` > 1."""

    def __init__(self, init: Callable[..., Any], init_args: tuple = (), workers: int = 1):
        self.init = init
        self.init_args = tuple(init_args)
        self.workers = max(1, int(workers))
        self._state: Any = None
        self._pool: ProcessPoolExecutor | None = None

    def run(
        self,
        compute: Compute,
        chunks: Sequence[Chunk],
        directory: Path | str | None = None,
        *,
        load: Callable[[Path, Chunk], Arrays | None] = load_chunk,
        progress: bool | ProgressView = False,
        desc: str = "",
        unit: str = "chunk",
        on_done: Callable[[Chunk, Arrays], None] | None = None,
    ) -> RunResult:
        """The arrays of every chunk: loaded with ``load(directory, chunk)`` when that
        returns them, else computed (and saved to ``directory`` when given). With
        ``progress`` a bar (:func:`progress_bar`) counts the chunks' sizes;
        ``on_done(chunk, arrays)`` is called in this process after each computed chunk is
        saved."""
        names = [c.name for c in chunks]
        if len(set(names)) != len(names):
            raise ValueError("chunk names must be unique")
        results: list[Arrays | None] = [None] * len(chunks)
        if directory is not None:
            directory = Path(directory)
            directory.mkdir(parents=True, exist_ok=True)
            results = [load(directory, c) for c in chunks]
        todo = [i for i, r in enumerate(results) if r is None]
        bar = None
        if chunks:
            total = sum(c.size for c in chunks)
            initial = total - sum(chunks[i].size for i in todo)
            bar = progress_bar(progress, desc, total, initial, unit)
        computed = []
        try:
            for i, out in self._compute(compute, [(i, chunks[i].args) for i in todo]):
                chunk, arrays = chunks[i], {k: np.asarray(v) for k, v in out.items()}
                if directory is not None:
                    save_npz(directory / f"{chunk.name}.npz", arrays)
                results[i] = arrays
                computed.append(chunk.name)
                if bar is not None:
                    bar.update(chunk.size)
                if on_done is not None:
                    on_done(chunk, arrays)
        finally:
            if bar is not None:
                bar.close()
        done = set(computed)
        return RunResult(list(results), tuple(n for n in names if n in done))

    def _compute(
        self, compute: Compute, tasks: list[tuple[int, Any]]
    ) -> Iterator[tuple[int, Arrays]]:
        """``(i, compute(state, args))`` for ``tasks`` = [(i, args)]: in order in this
        process, in completion order from the pool."""
        if not tasks:
            return
        if self.workers == 1:
            if self._state is None:
                self._state = self.init(*self.init_args)
            for i, args in tasks:
                yield i, compute(self._state, args)
            return
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                self.workers,
                mp_context=mp.get_context("spawn"),
                initializer=_init_worker,
                initargs=(self.init, self.init_args),
            )
        futures = {self._pool.submit(_compute_in_worker, compute, args): i for i, args in tasks}
        try:
            for f in as_completed(futures):
                yield futures[f], f.result()
        finally:
            for f in futures:
                f.cancel()

    def close(self) -> None:
        """Close this process's state (if it has ``close``) and shut the pool down."""
        if self._state is not None:
            close = getattr(self._state, "close", None)
            self._state = None
            if close is not None:
                close()
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None

    def __enter__(self) -> Runner:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = [
    "Arrays",
    "Bar",
    "Chunk",
    "ProgressView",
    "RunResult",
    "Runner",
    "job_dir",
    "load_chunk",
    "load_npz",
    "params_key",
    "progress_bar",
    "save_npz",
]
