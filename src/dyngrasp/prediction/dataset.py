"""Training data of the LSTM predictor: conveyor sequences from :mod:`dyngrasp.motions`.

Sequences. For each of the three path families of the paper (``linear``, ``circular``,
``sinusoidal``) ``n`` tasks are drawn with :func:`dyngrasp.motions.sample_task` (object
``cube``: the motion does not depend on the object), alternating the robots UR5 and Mico
(their distance ranges and speeds) and, for the linear family, cycling through the
chord scenarios ``linear``, ``varyspeed``, ``zmotion`` and ``slab`` (constant speed,
constant acceleration, vertical drift, slow line). Half of the tasks keep the scenario's
speed; the other half multiply it by a factor uniform in
:data:`SPEED_SCALE_RANGE`, so the network sees speeds around the paper's. The training
tasks use the seeds ``TRAIN_SEED_BASE + seed``, disjoint from the small seeds of the
benchmark's tasks.

Each task's pad-centre position (m, robot base frame) is sampled every ``dt`` s (0.2 s,
5 Hz, the paper's observation rate) from a random start phase in ``[0, dt)`` to the end
of the path.

Windows. A sample is ``W`` consecutive positions (the input window, oldest first) and the
true positions at the next ``K`` samples (the horizons ``dt, 2 dt, .., K dt`` s after the
window's last point); windows whose horizons pass the end of the path are not used (the
pad stops there). ``windows_per_sequence`` windows (30 for training, 8 for validation)
are drawn per sequence at random offsets, so long paths (sinusoids last 100 s) do not
swamp short ones. A tenth of each family's sequences is held out for validation.

Observation noise is added at training time, not here (see
:mod:`dyngrasp.prediction.train_lstm`): these windows are noise-free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dyngrasp.motions import ConveyorMotion, sample_task

__all__ = [
    "DT_S",
    "FAMILIES",
    "FAMILY_SCENARIOS",
    "ROBOTS",
    "SPEED_SCALE_RANGE",
    "TRAIN_SEED_BASE",
    "WindowSet",
    "build_dataset",
    "family_sequences",
    "make_windows",
    "sequence_positions",
]

DT_S = 0.2
"""Sampling interval (s) of the sequences: 5 Hz, the paper's observation rate."""

FAMILIES = ("linear", "circular", "sinusoidal")
"""The paper's three training path families."""

FAMILY_SCENARIOS: dict[str, tuple[str, ...]] = {
    "linear": ("linear", "varyspeed", "zmotion", "slab"),
    "circular": ("circular",),
    "sinusoidal": ("sinusoid",),
}
"""Scenarios of :mod:`dyngrasp.motions` whose tasks make up each family."""

ROBOTS = ("ur5", "mico")
"""Robots whose scenario parameters (distance range, speed) the tasks use, alternately."""

SPEED_SCALE_RANGE = (0.5, 1.5)
"""Range of the speed factor applied to half of the tasks."""

TRAIN_SEED_BASE = 1_000_000
"""Offset of the task seeds used for training (benchmarks use small seeds)."""

OBJECT = "cube"


def sequence_positions(motion: ConveyorMotion, dt_s: float, phase_s: float) -> np.ndarray:
    """Positions (N, 3) m of ``motion`` at ``phase_s + k dt_s`` up to its duration."""
    n = int(np.floor((motion.duration - phase_s) / dt_s + 1e-9)) + 1
    return motion.position(phase_s + dt_s * np.arange(max(n, 0)))


def family_sequences(family: str, n: int, seed: int = 0, dt_s: float = DT_S) -> list[np.ndarray]:
    """``n`` noise-free position sequences (each (N_i, 3) m, every ``dt_s`` s) of ``family``.

    Deterministic in ``(family, n, seed, dt_s)``; see the module docstring for the draws.
    """
    scenarios = FAMILY_SCENARIOS[family]
    rng = np.random.default_rng([seed, FAMILIES.index(family)])
    out = []
    for k in range(n):
        robot = ROBOTS[k % len(ROBOTS)]
        scenario = scenarios[(k // len(ROBOTS)) % len(scenarios)]
        scale = 1.0 if rng.random() < 0.5 else float(rng.uniform(*SPEED_SCALE_RANGE))
        task = sample_task(robot, scenario, OBJECT, k, TRAIN_SEED_BASE + seed, scale)
        phase = float(rng.uniform(0.0, dt_s))
        out.append(sequence_positions(ConveyorMotion(task), dt_s, phase))
    return out


@dataclass(frozen=True)
class WindowSet:
    """Noise-free samples: ``windows`` (N, W, 3) m, ``future`` (N, K, 3) m, ``family`` (N,)
    index into :data:`FAMILIES`."""

    windows: np.ndarray
    future: np.ndarray
    family: np.ndarray

    def __len__(self) -> int:
        return int(self.windows.shape[0])

    def subset(self, idx: np.ndarray) -> WindowSet:
        return WindowSet(self.windows[idx], self.future[idx], self.family[idx])


def make_windows(
    sequences: list[np.ndarray],
    window: int,
    n_horizons: int,
    windows_per_sequence: int,
    rng: np.random.Generator,
    family: int = 0,
) -> WindowSet:
    """Draw up to ``windows_per_sequence`` (input window, future) pairs per sequence.

    Offsets are drawn without replacement among the valid ones (all of them when there
    are fewer); a sequence shorter than ``window + n_horizons`` gives none.
    """
    span = window + n_horizons
    ws, fs = [], []
    for seq in sequences:
        n_valid = seq.shape[0] - span + 1
        if n_valid <= 0:
            continue
        k = min(windows_per_sequence, n_valid)
        starts = np.sort(rng.choice(n_valid, size=k, replace=False))
        idx = starts[:, None] + np.arange(span)[None, :]
        chunk = seq[idx]
        ws.append(chunk[:, :window])
        fs.append(chunk[:, window:])
    if not ws:
        empty = np.zeros((0, window, 3))
        return WindowSet(empty, np.zeros((0, n_horizons, 3)), np.zeros(0, dtype=np.int64))
    w = np.concatenate(ws)
    return WindowSet(w, np.concatenate(fs), np.full(w.shape[0], family, dtype=np.int64))


def build_dataset(
    n_per_family: int,
    window: int,
    n_horizons: int,
    windows_per_sequence: int,
    seed: int = 0,
    dt_s: float = DT_S,
    val_windows_per_sequence: int = 8,
) -> tuple[WindowSet, WindowSet]:
    """Training and validation windows over the three families (``window`` steps each).

    Sequences (not windows) are split: a random tenth (at least one) of each family's
    sequences goes to validation, so no validation window overlaps a training one.
    """
    rng = np.random.default_rng([seed, 7])
    train, val = [], []
    for f, name in enumerate(FAMILIES):
        seqs = family_sequences(name, n_per_family, seed, dt_s)
        n_val = max(1, len(seqs) // 10)
        is_val = np.zeros(len(seqs), dtype=bool)
        is_val[rng.permutation(len(seqs))[:n_val]] = True
        tr = [s for k, s in enumerate(seqs) if not is_val[k]]
        va = [s for k, s in enumerate(seqs) if is_val[k]]
        train.append(make_windows(tr, window, n_horizons, windows_per_sequence, rng, f))
        val.append(make_windows(va, window, n_horizons, val_windows_per_sequence, rng, f))

    def cat(parts: list[WindowSet]) -> WindowSet:
        return WindowSet(
            np.concatenate([p.windows for p in parts]),
            np.concatenate([p.future for p in parts]),
            np.concatenate([p.family for p in parts]),
        )

    return cat(train), cat(val)
