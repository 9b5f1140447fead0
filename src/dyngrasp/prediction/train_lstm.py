"""Train the LSTM predictor (torch, the ``train`` extra) and write numpy weights.

``build_predictor(quick=False)`` trains the two shipped weight sets (:data:`CONFIGS`)
into ``src/dyngrasp/data/predictor/``: ``lstm-<variant>.npz`` (float32 arrays in torch's
layout, compressed, no pickle) and ``lstm-<variant>.json`` (the configuration, dataset
sizes, seed, epochs, validation loss and errors, version). ``build_predictor(quick=True)``
trains tiny versions on tiny datasets (seconds) into a temporary directory or
``out_dir``, for tests.

Network: the paper's ``LSTM(100) -> Dense(100) -> ReLU -> Dense(100) -> ReLU ->
Dense(K x 3)`` with ``K`` = 10 horizons 0.2 .. 2.0 s; inputs and outputs normalised as
:mod:`dyngrasp.prediction.lstm` documents. Data: :func:`dataset.build_dataset`, 2000
sequences per family (linear, circular, sinusoidal), 30 windows at random offsets per
training sequence; a tenth of the sequences (8 windows each) held out for validation.

Two weight sets, one per observation-noise regime, as the Kalman filter's ``sigma`` is
matched to the noise. One network for both did not work: trained on 1-6 mm noise it
was off by 1.3 mm at 1 s on noise-free validation windows (0.25 mm for a noise-free
one), and a mixture weighted towards the clean samples was still at 13 mm under 5 mm noise
after 6 epochs (the noisy samples' irreducible error otherwise drowns the clean ones' sub-millimetre
errors):

* ``clean`` (simulation poses): windows of 3 to 25 steps (0.4 to 4.8 s); a quarter of
  the batches use the full 25, the others a length uniform in 3..25, so the network
  predicts from the third observation on; half the samples noise-free, half with
  Gaussian noise of std uniform in [0, 1] mm; 30 epochs.
* ``noisy`` (real pose estimates): windows of 3 to 50 steps (0.4 to 9.8 s: longer
  windows average noise down); a quarter of the batches at the full 50, the others a
  length uniform in 3..50; noise std uniform in [1, 6] mm; 16 epochs.

Short windows matter: a trial's grasp is often planned 2 s into it, before a long
window has filled, and the Kalman filter answers until the network can. Trained on full
windows only (25 steps, 6 epochs), the ``clean`` network answered after 4.8 s; with
windows from 3 steps, half the batches full and 6 epochs, it lost to the filter at 1 s
of history (circles 1.37 against 1.22 mm, 1 s ahead); a quarter full and 30 epochs beat
it at every history length on circles and sinusoids (``dyngrasp bench prediction --by
history``).

Both predict from the window's last point (``origin='last'``); the window's mean as
origin (:data:`~dyngrasp.prediction.lstm.ORIGINS`), optionally with the current
position as an extra zero horizon (``zero_horizon``), measured worse at 1 mm noise.

Noise is added to the input windows only (redrawn every epoch; the targets are the true
positions), per axis. Loss: mean squared error over the ``K x 3`` outputs (normalised
units), each sample weighted by ``((floor + noise_max) / (floor + sigma))^2`` (normalised
to mean 1), a Gaussian likelihood whose scale follows the sample's noise ``sigma``;
``floor`` is 0.25 mm for ``clean`` (noise-free samples weigh 25x the 1 mm ones) and 1 m
for ``noisy`` (uniform weights).

Optimiser: Adam, learning rate 2e-3 warmed up linearly over the first epoch, then a
cosine decay to 2e-5; gradient norm clipped at 1; batches of 256; 6 epochs (``clean``)
or 8 (``noisy``: it was still improving, 8 cut its validation loss by a fifth). The weights
of the epoch with the lowest validation loss (the training objective on the held-out
windows at full length, with seeded noise) are kept. The JSON also reports the mean
validation error (mm) per horizon and family, noise-free and with 0.5 mm (``clean``) or
5 mm (``noisy``) noise, at the longest and shortest window.

Deterministic for a given configuration: numpy generators seeded from ``seed``,
``torch.manual_seed(seed)``, one torch thread (``threads``).
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.files import atomic_write_text
from dyngrasp.prediction.dataset import DT_S, FAMILIES, WindowSet, build_dataset
from dyngrasp.prediction.lstm import (
    PARAM_NAMES,
    WEIGHTS_DIR,
    lstm_forward,
    normalise_windows,
    output_targets,
    weights_paths,
)

__all__ = [
    "CONFIGS",
    "TrainConfig",
    "build_predictor",
    "make_torch_net",
    "net_params",
    "quick_config",
    "train",
    "write_weights",
]

FORMAT_VERSION = 1


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a trained model (stored in the JSON)."""

    window: int = 25
    min_window: int = 25
    p_full_window: float = 1.0
    n_horizons: int = 10
    dt_s: float = DT_S
    scale_m: float = 0.1
    origin: str = "last"
    zero_horizon: bool = False
    hidden: int = 100
    dense: int = 100
    n_per_family: int = 2000
    windows_per_sequence: int = 30
    epochs: int = 6
    batch: int = 256
    lr: float = 2e-3
    lr_min: float = 2e-5
    variant: str = "clean"
    noise_min_m: float = 0.0
    noise_max_m: float = 0.001
    p_clean: float = 0.5
    sigma_floor_m: float = 0.00025
    val_noise_m: float = 0.0005
    seed: int = 0
    threads: int = 1

    @property
    def horizons_s(self) -> list[float]:
        """Trained horizons (s): ``k dt`` for ``k = 1 .. n_horizons`` (and 0 first if
        ``zero_horizon``)."""
        first = 0 if self.zero_horizon else 1
        return [round(self.dt_s * k, 10) for k in range(first, self.n_horizons + 1)]


CONFIGS: dict[str, TrainConfig] = {
    "clean": TrainConfig(min_window=3, p_full_window=0.25, epochs=30),
    "noisy": TrainConfig(
        variant="noisy",
        window=50,
        min_window=3,
        p_full_window=0.25,
        epochs=16,
        noise_min_m=0.001,
        noise_max_m=0.006,
        p_clean=0.0,
        sigma_floor_m=1.0,
        val_noise_m=0.005,
    ),
}
"""The shipped configurations, one per weight set of :data:`~.lstm.VARIANTS`."""


def quick_config(cfg: TrainConfig) -> TrainConfig:
    """A tiny version of ``cfg`` (seconds to train) for tests."""
    return replace(cfg, n_per_family=20, windows_per_sequence=8, epochs=2, batch=64)


def _torch():
    try:
        import torch
    except ImportError:
        raise DyngraspError(
            "training the LSTM predictor needs torch: pip install 'dyngrasp[train]' "
            "(CPU wheel: pip install torch==2.13.0)"
        ) from None
    return torch


def make_torch_net(hidden: int = 100, dense: int = 100, n_out: int = 30):
    """The paper's network as a torch module: input (B, W, 3) -> output (B, n_out)."""
    torch = _torch()
    nn = torch.nn

    class Net(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.lstm = nn.LSTM(3, hidden, batch_first=True)
            self.dense1 = nn.Linear(hidden, dense)
            self.dense2 = nn.Linear(dense, dense)
            self.out = nn.Linear(dense, n_out)

        def forward(self, x):
            h, _ = self.lstm(x)
            z = torch.relu(self.dense1(h[:, -1]))
            z = torch.relu(self.dense2(z))
            return self.out(z)

    return Net()


def net_params(net) -> dict[str, np.ndarray]:
    """The numpy arrays (:data:`~dyngrasp.prediction.lstm.PARAM_NAMES`) of a torch net."""
    src = {
        "lstm_w_ih": net.lstm.weight_ih_l0,
        "lstm_w_hh": net.lstm.weight_hh_l0,
        "lstm_b_ih": net.lstm.bias_ih_l0,
        "lstm_b_hh": net.lstm.bias_hh_l0,
        "dense1_w": net.dense1.weight,
        "dense1_b": net.dense1.bias,
        "dense2_w": net.dense2.weight,
        "dense2_b": net.dense2.bias,
        "out_w": net.out.weight,
        "out_b": net.out.bias,
    }
    return {k: src[k].detach().cpu().numpy().astype(np.float32).copy() for k in PARAM_NAMES}


def _batch(
    data: WindowSet,
    sigma: np.ndarray,
    rng: np.random.Generator,
    cfg: TrainConfig,
    steps: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Noisy normalised inputs (B, steps, 3) and targets (B, K*3) of ``data``."""
    w = data.windows if steps is None else data.windows[:, -steps:]
    noisy = w + rng.standard_normal(w.shape) * sigma[:, None, None]
    x, ref, rot = normalise_windows(noisy, cfg.scale_m, cfg.origin)
    future = data.future
    if cfg.zero_horizon:
        future = np.concatenate([data.windows[:, -1:], future], axis=1)
    y = output_targets(future, ref, rot, cfg.scale_m)
    return x.astype(np.float32), y.astype(np.float32)


def _noise_sigmas(cfg: TrainConfig, n: int, rng: np.random.Generator) -> np.ndarray:
    clean = rng.random(n) < cfg.p_clean
    return np.where(clean, 0.0, rng.uniform(cfg.noise_min_m, cfg.noise_max_m, n))


def _weights(cfg: TrainConfig, sigma: np.ndarray) -> np.ndarray:
    w = ((cfg.sigma_floor_m + cfg.noise_max_m) / (cfg.sigma_floor_m + sigma)) ** 2
    return w / w.mean()


def _forward_all(params: dict[str, np.ndarray], x: np.ndarray) -> np.ndarray:
    outs = [lstm_forward(params, x[i : i + 2048]) for i in range(0, len(x), 2048)]
    return np.concatenate(outs).astype(float)


def _val_errors(
    params: dict[str, np.ndarray],
    val: WindowSet,
    cfg: TrainConfig,
    noise_m: float,
    steps: int | None = None,
) -> dict[str, Any]:
    """Mean position errors (mm) per horizon and family on ``val`` with ``noise_m`` noise,
    inputs of ``steps`` (default ``cfg.window``) steps."""
    steps = cfg.window if steps is None else steps
    rng = np.random.default_rng([cfg.seed, 99, int(round(noise_m * 1e6))])
    x, y = _batch(val, np.full(len(val), noise_m), rng, cfg, steps)
    out = _forward_all(params, x)
    err = np.linalg.norm((out - y).reshape(len(y), -1, 3), axis=2) * cfg.scale_m * 1000
    per_family = {}
    for f, name in enumerate(FAMILIES):
        sel = val.family == f
        if np.any(sel):
            per_family[name] = [round(float(v), 4) for v in err[sel].mean(axis=0)]
    return {
        "noise_m": noise_m,
        "steps": steps,
        "mean_mm_per_horizon": [round(float(v), 4) for v in err.mean(axis=0)],
        "mean_mm_per_family_horizon": per_family,
    }


class _ValLoss:
    """The training objective on the validation windows, with fixed (seeded) noise."""

    def __init__(self, val: WindowSet, cfg: TrainConfig) -> None:
        rng = np.random.default_rng([cfg.seed, 98])
        sigma = _noise_sigmas(cfg, len(val), rng)
        self.weight = _weights(cfg, sigma)
        self.x, self.y = _batch(val, sigma, rng, cfg)

    def __call__(self, params: dict[str, np.ndarray]) -> float:
        out = _forward_all(params, self.x)
        return float(np.mean(((out - self.y) ** 2).mean(axis=1) * self.weight))


def _lr(cfg: TrainConfig, step: int, steps_per_epoch: int, total: int) -> float:
    if step < steps_per_epoch:
        return cfg.lr * (step + 1) / steps_per_epoch
    c = (step - steps_per_epoch) / max(1, total - steps_per_epoch - 1)
    return cfg.lr_min + 0.5 * (cfg.lr - cfg.lr_min) * (1.0 + np.cos(np.pi * min(c, 1.0)))


def train(
    cfg: TrainConfig, log: Callable[[str], None] = print
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Train per ``cfg``; returns the numpy parameters and the metadata for the JSON."""
    torch = _torch()
    t_start = time.perf_counter()
    cpu_start = time.process_time()
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    train_set, val_set = build_dataset(
        cfg.n_per_family, cfg.window, cfg.n_horizons, cfg.windows_per_sequence, cfg.seed, cfg.dt_s
    )
    if len(train_set) == 0 or len(val_set) == 0:
        raise DyngraspError("the LSTM dataset is empty: increase n_per_family")
    val_loss = _ValLoss(val_set, cfg)
    net = make_torch_net(cfg.hidden, cfg.dense, 3 * len(cfg.horizons_s))
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    n = len(train_set)
    steps_per_epoch = max(1, n // cfg.batch)
    total = steps_per_epoch * cfg.epochs
    rng = np.random.default_rng([cfg.seed, 3])
    best: tuple[float, dict[str, np.ndarray], int] | None = None
    history = []
    step = 0
    for epoch in range(cfg.epochs):
        net.train()
        order = rng.permutation(n)
        sigma = _noise_sigmas(cfg, n, rng)
        weight = _weights(cfg, sigma).astype(np.float32)
        running = 0.0
        for b in range(steps_per_epoch):
            idx = order[b * cfg.batch : (b + 1) * cfg.batch]
            full = rng.random() < cfg.p_full_window
            steps = cfg.window if full else int(rng.integers(cfg.min_window, cfg.window + 1))
            x, y = _batch(train_set.subset(idx), sigma[idx], rng, cfg, steps)
            for g in opt.param_groups:
                g["lr"] = _lr(cfg, step, steps_per_epoch, total)
            pred = net(torch.from_numpy(x))
            per_sample = ((pred - torch.from_numpy(y)) ** 2).mean(dim=1)
            loss = (per_sample * torch.from_numpy(weight[idx])).mean()
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
            opt.step()
            running += float(loss.detach())
            step += 1
        params = net_params(net)
        vl = val_loss(params)
        history.append(
            {
                "epoch": epoch + 1,
                "train_loss": running / steps_per_epoch,
                "val_loss": vl,
                "seconds": round(time.perf_counter() - t_start, 1),
            }
        )
        log(json.dumps(history[-1]))
        if best is None or vl < best[0]:
            best = (vl, params, epoch + 1)
    assert best is not None
    params = best[1]
    meta = {
        "version": FORMAT_VERSION,
        "variant": cfg.variant,
        "network": f"LSTM({cfg.hidden}) -> Dense({cfg.dense}) -> ReLU -> Dense({cfg.dense}) "
        f"-> ReLU -> Dense({3 * len(cfg.horizons_s)})",
        "window": cfg.window,
        "min_window": cfg.min_window,
        "dt_s": cfg.dt_s,
        "horizons_s": cfg.horizons_s,
        "scale_m": cfg.scale_m,
        "origin": cfg.origin,
        "normalisation": "inputs: window minus its first point, turned about z so that "
        "last - first points along +x, divided by scale_m; outputs: future positions "
        "minus the origin (the window's last point, or its mean) in the same frame, "
        "divided by scale_m",
        "noise_augmentation": {
            "p_clean": cfg.p_clean,
            "noise_min_m": cfg.noise_min_m,
            "noise_max_m": cfg.noise_max_m,
            "sigma_floor_m": cfg.sigma_floor_m,
        },
        "dataset": {
            "families": list(FAMILIES),
            "n_sequences_per_family": cfg.n_per_family,
            "windows_per_sequence": cfg.windows_per_sequence,
            "n_train_windows": len(train_set),
            "n_val_windows": len(val_set),
        },
        "config": asdict(cfg),
        "seed": cfg.seed,
        "epochs": cfg.epochs,
        "best_epoch": best[2],
        "val_loss": best[0],
        "val_errors": [
            _val_errors(params, val_set, cfg, noise, steps)
            for steps in (cfg.window, cfg.min_window)
            for noise in (0.0, cfg.val_noise_m)
        ],
        "history": history,
        "train_seconds": round(time.perf_counter() - t_start, 1),
        "train_cpu_seconds": round(time.process_time() - cpu_start, 1),
        "torch_version": torch.__version__,
    }
    return params, meta


def write_weights(params: dict[str, np.ndarray], meta: dict[str, Any], out_dir: Path) -> Path:
    """Write ``lstm-<variant>.npz`` (compressed, no pickle) and ``.json`` into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    npz, meta_path = weights_paths(out_dir, meta["variant"])
    tmp = npz.with_name(f".{npz.stem}.{os.getpid()}.tmp.npz")
    np.savez_compressed(tmp, **{k: params[k] for k in PARAM_NAMES})
    os.replace(tmp, npz)
    atomic_write_text(meta_path, json.dumps(meta, indent=1) + "\n")
    return npz


def build_predictor(quick: bool, out_dir: Path | None = None, log: Any = None) -> dict:
    """Train the LSTM predictor's weight sets and write them; returns a JSON-able summary.

    Trains every configuration of :data:`CONFIGS` (``clean`` and ``noisy``). ``quick``:
    tiny datasets and two epochs each (seconds), written to ``out_dir`` or a new
    temporary directory. Full: the shipped configurations, written to ``out_dir`` or the
    package's ``data/predictor/``. ``log`` receives one line per epoch (default: silent).
    """
    if out_dir is None:
        out_dir = Path(tempfile.mkdtemp(prefix="dyngrasp-lstm-")) if quick else WEIGHTS_DIR
    out_dir = Path(out_dir)
    summary: dict[str, Any] = {"out_dir": str(out_dir), "quick": bool(quick), "variants": {}}
    for name, cfg in CONFIGS.items():
        cfg = quick_config(cfg) if quick else cfg
        params, meta = train(cfg, log=log or (lambda _line: None))
        if quick:
            meta["quick"] = True
        npz = write_weights(params, meta, out_dir)
        summary["variants"][name] = {
            "weights": str(npz),
            "bytes": npz.stat().st_size,
            "train_seconds": meta["train_seconds"],
            "train_cpu_seconds": meta["train_cpu_seconds"],
            "best_epoch": meta["best_epoch"],
            "val_loss": meta["val_loss"],
            "horizons_s": meta["horizons_s"],
            "val_mean_mm_per_horizon": {
                f"noise_{1000 * v['noise_m']:g}mm_steps_{v['steps']}": v["mean_mm_per_horizon"]
                for v in meta["val_errors"]
            },
        }
    return summary
