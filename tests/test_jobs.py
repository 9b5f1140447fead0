"""The chunked job runner: resuming, worker processes, parameter-keyed directories."""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest

from dyngrasp.jobs import Chunk, Runner, job_dir, load_npz, save_npz

#: Chunk indices computed in this process, in order.
CALLS: list[int] = []
#: Times ``_State`` was made in this process.
INITS = 0


class _State:
    """A worker's state: a scale, and the chunk index at which to fail (None: never)."""

    def __init__(self, scale: float, fail_at: int | None = None):
        global INITS
        INITS += 1
        self.scale = scale
        self.fail_at = fail_at
        self.closed = False

    def close(self) -> None:
        self.closed = True


def _compute(state: _State, c: int) -> dict[str, np.ndarray]:
    if c == state.fail_at:
        raise RuntimeError(f"interrupted at chunk {c}")
    CALLS.append(c)
    rng = np.random.default_rng(c)
    return {
        "x": state.scale * rng.standard_normal(5),
        "n": np.arange(c, c + 3),
        "pid": np.int64(os.getpid()),
        "inits": np.int64(INITS),
    }


def _chunks(n: int = 6) -> list[Chunk]:
    return [Chunk(f"c{c}", c, size=c + 1) for c in range(n)]


def test_an_interrupted_run_resumes_with_only_the_missing_chunks(tmp_path):
    CALLS.clear()
    with pytest.raises(RuntimeError, match="chunk 3"), Runner(_State, (2.0, 3)) as runner:
        runner.run(_compute, _chunks(), tmp_path)
    assert CALLS == [0, 1, 2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c0.npz", "c1.npz", "c2.npz"]

    CALLS.clear()
    runner = Runner(_State, (2.0,))
    with runner:
        done = runner.run(_compute, _chunks(), tmp_path)
        state = runner._state
    assert CALLS == [3, 4, 5] and done.computed == ("c3", "c4", "c5") and done.resumed == 3
    assert state.closed and runner._state is None
    for c, arrays in enumerate(done.arrays):
        expected = 2.0 * np.random.default_rng(c).standard_normal(5)
        np.testing.assert_array_equal(arrays["x"], expected)
        np.testing.assert_array_equal(arrays["n"], np.arange(c, c + 3))
        np.testing.assert_array_equal(load_npz(tmp_path / f"c{c}.npz")["x"], expected)

    # Nothing left to do: no state is made; a file that does not load is computed again.
    CALLS.clear()
    (tmp_path / "c4.npz").write_bytes(b"not an npz")
    inits = INITS
    with Runner(_State, (2.0,)) as runner:
        again = runner.run(_compute, _chunks()[:4], tmp_path)
        assert again.computed == () and runner._state is None
        fixed = runner.run(_compute, _chunks(), tmp_path)
    assert INITS == inits + 1 and CALLS == [4] and fixed.computed == ("c4",)
    for a, b in zip(done.arrays, fixed.arrays, strict=True):
        np.testing.assert_array_equal(a["x"], b["x"])


def test_two_workers_give_the_results_of_one(tmp_path):
    with Runner(_State, (0.5,), workers=1) as runner:
        one = runner.run(_compute, _chunks(), tmp_path / "one")
    seen: list[str] = []
    with Runner(_State, (0.5,), workers=2) as runner:
        two = runner.run(
            _compute, _chunks(), tmp_path / "two", on_done=lambda c, a: seen.append(c.name)
        )
        more = runner.run(_compute, [Chunk("c9", 9)], tmp_path / "two")
    assert two.computed == tuple(f"c{c}" for c in range(6)) and more.computed == ("c9",)
    assert sorted(seen) == sorted(two.computed)
    pids = {int(a["pid"]) for a in [*two.arrays, *more.arrays]}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2
    # Each worker made its state once and kept it for every chunk, across runs.
    assert all(int(a["inits"]) == 1 for a in [*two.arrays, *more.arrays])
    for a, b in zip(one.arrays, two.arrays, strict=True):
        assert a.keys() == b.keys()
        np.testing.assert_array_equal(a["x"], b["x"])
        np.testing.assert_array_equal(a["n"], b["n"])
    for c in range(6):
        saved = load_npz(tmp_path / "two" / f"c{c}.npz")
        np.testing.assert_array_equal(saved["x"], one.arrays[c]["x"])


def test_a_changed_parameter_gives_another_cache_directory(tmp_path, monkeypatch):
    monkeypatch.setenv("DYNGRASP_CACHE", str(tmp_path))
    params = {"grid": {"r": 0.1, "n": 3}, "seed": 0}
    d = job_dir("toy", "ur5-", params)
    assert d.is_dir() and d.parent == tmp_path / "toy" and d.name.startswith("ur5-")
    assert job_dir("toy", "ur5-", {"seed": 0, "grid": {"n": 3, "r": 0.1}}) == d
    assert job_dir("toy", "ur5-", {**params, "seed": 1}) != d
    assert job_dir("toy", "ur5-", {**params, "grid": {"r": 0.1, "n": 4}}) != d
    assert job_dir("toy", "mico-", params) != d

    from dyngrasp.grasps.grasp_set import GraspSet
    from dyngrasp.quality.collect import CollectConfig, collection_dir

    grasps = GraspSet("cube", "ur5", np.eye(4)[None], np.eye(4)[None], np.ones(1), np.ones(1))
    cfg = CollectConfig()
    base = collection_dir("ur5", "cube", cfg, grasps)
    assert collection_dir("ur5", "cube", replace(cfg, n_attempts=7), grasps) == base
    assert collection_dir("ur5", "cube", replace(cfg, approach_s=0.9), grasps) != base
    moved = replace(grasps, grasps=grasps.grasps + 0.001)
    assert collection_dir("ur5", "cube", cfg, moved) != base


def test_chunks_need_no_pickle(tmp_path):
    with pytest.raises(TypeError, match="object"):
        save_npz(tmp_path / "x.npz", {"a": np.array([None, 1])})
    assert list(tmp_path.iterdir()) == []
    save_npz(tmp_path / "y.npz", {"s": np.array("text"), "b": np.ones(2, bool)})
    y = load_npz(tmp_path / "y.npz")
    assert str(y["s"]) == "text" and y["b"].dtype == bool
    assert load_npz(tmp_path / "y.npz", ["s", "missing"]) is None
