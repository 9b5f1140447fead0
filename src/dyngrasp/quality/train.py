"""Train the motion-aware grasp quality network (torch, the ``train`` extra).

Network (the paper's): features (:mod:`dyngrasp.quality.features`, 21) standardised by
the training set's mean and standard deviation -> Linear(512) -> ReLU -> Linear(512) ->
ReLU -> Linear(1) -> sigmoid, the probability that the grasp attempt succeeds. Loss:
binary cross-entropy; Adam (learning rate ``lr``, weight decay ``weight_decay``),
mini-batches of ``batch``, ``epochs`` epochs (100, as the paper); the weights after the
last epoch are kept (the held-out set is never used to choose them).

The batch, learning rate and weight decay were chosen on an inner validation split of
the training attempts (a quarter of them, never the held-out set) of the UR5's
bleach_cleanser, mustard_bottle and potted_meat_can, 5000 attempts each, by accuracy
and BCE after epoch 100: batches of 256 at 3e-4 without weight decay gave accuracy
0.949 / 0.940 / 0.951 (BCE 0.154 / 0.153 / 0.136); at 1e-4 with weight decay 1e-4
0.941 / 0.928 / 0.940 (0.149 / 0.180 / 0.152); at 1e-3 0.944 / 0.947 / 0.944 with a
higher BCE (0.20 / 0.19 / 0.24, overconfident); batches of 512 at 1e-3 0.937 / 0.947 on
the last two. The network stays the paper's, without dropout or early stopping.

Held-out split: a seeded random ``test_fraction`` of the attempts, stratified by label
(each class split in the same proportion). Metrics on it at threshold 0.5, computed
with the shipped (float16-rounded) weights in numpy: accuracy, FPR = FP / (FP + TN)
(failed attempts predicted to succeed), FNR = FN / (FN + TP), the accuracy of always
predicting the majority class, mean binary cross-entropy and ROC AUC.

Deterministic for a given configuration and data: ``torch.manual_seed(seed)``, numpy
generators seeded from ``seed``, one torch thread.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.quality.features import FEATURE_NAMES
from dyngrasp.quality.model import PARAM_NAMES, mlp_forward

__all__ = ["TrainConfig", "classification_metrics", "make_torch_net", "split", "train"]


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a trained model from its data (stored in the JSON)."""

    hidden: int = 512
    epochs: int = 100
    batch: int = 256
    lr: float = 3e-4
    weight_decay: float = 0.0
    test_fraction: float = 0.2
    seed: int = 0
    threads: int = 1


def _torch():
    try:
        import torch
    except ImportError:
        raise DyngraspError(
            "training the motion-aware model needs torch: pip install 'dyngrasp[train]' "
            "(CPU wheel: pip install torch==2.13.0)"
        ) from None
    return torch


def make_torch_net(n_in: int = len(FEATURE_NAMES), hidden: int = 512):
    """The network as a torch module: standardised features (B, n_in) -> logits (B,)."""
    torch = _torch()
    nn = torch.nn

    class Net(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.fc1 = nn.Linear(n_in, hidden)
            self.fc2 = nn.Linear(hidden, hidden)
            self.out = nn.Linear(hidden, 1)

        def forward(self, x):
            z = torch.relu(self.fc1(x))
            z = torch.relu(self.fc2(z))
            return self.out(z)[:, 0]

    return Net()


def net_params(net, mean: np.ndarray, std: np.ndarray, dtype=np.float16) -> dict[str, np.ndarray]:
    """The arrays of :data:`~dyngrasp.quality.model.PARAM_NAMES` of a torch net: weights
    as (in, out) matrices in ``dtype``, the standardisation in float32."""

    def arr(t, transpose: bool = False) -> np.ndarray:
        a = t.detach().cpu().numpy()
        return np.ascontiguousarray(a.T if transpose else a).astype(dtype)

    return {
        "mean": np.asarray(mean, np.float32),
        "std": np.asarray(std, np.float32),
        "w1": arr(net.fc1.weight, True),
        "b1": arr(net.fc1.bias),
        "w2": arr(net.fc2.weight, True),
        "b2": arr(net.fc2.bias),
        "w3": arr(net.out.weight, True),
        "b3": arr(net.out.bias),
    }


def load_into_torch(params: dict[str, np.ndarray]):
    """A torch net holding ``params`` (the inverse of :func:`net_params`), for tests."""
    torch = _torch()
    w1 = np.asarray(params["w1"], np.float32)
    net = make_torch_net(w1.shape[0], w1.shape[1])
    with torch.no_grad():
        for layer, w, b in ((net.fc1, "w1", "b1"), (net.fc2, "w2", "b2"), (net.out, "w3", "b3")):
            layer.weight.copy_(torch.from_numpy(np.asarray(params[w], np.float32).T.copy()))
            layer.bias.copy_(torch.from_numpy(np.asarray(params[b], np.float32).copy()))
    return net


def split(labels: np.ndarray, test_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices (train, test): a seeded random ``test_fraction`` of each class held out."""
    labels = np.asarray(labels, bool)
    rng = np.random.default_rng([int(seed), 7])
    train, test = [], []
    for value in (False, True):
        idx = np.flatnonzero(labels == value)
        idx = idx[rng.permutation(len(idx))]
        k = int(round(test_fraction * len(idx)))
        test.append(idx[:k])
        train.append(idx[k:])
    return np.sort(np.concatenate(train)), np.sort(np.concatenate(test))


def _auc(labels: np.ndarray, scores: np.ndarray) -> float | None:
    """ROC AUC by the rank statistic (ties averaged); None when one class is absent."""
    labels = np.asarray(labels, bool)
    n_pos, n_neg = int(labels.sum()), int((~labels).sum())
    if n_pos == 0 or n_neg == 0:
        return None
    order = np.argsort(scores, kind="stable")
    ranks = np.empty(len(scores))
    s = np.asarray(scores)[order]
    i = 0
    while i < len(s):
        j = i
        while j + 1 < len(s) and s[j + 1] == s[i]:
            j += 1
        ranks[order[i : j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    return float((ranks[labels].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def classification_metrics(labels: np.ndarray, prob: np.ndarray) -> dict[str, Any]:
    """Accuracy, FPR, FNR (None when undefined), majority-class accuracy, mean BCE, AUC,
    counts, of probabilities ``prob`` against boolean ``labels`` at threshold 0.5."""
    y = np.asarray(labels, bool)
    prob = np.asarray(prob, float)
    pred = prob >= 0.5
    tp = int(np.sum(pred & y))
    tn = int(np.sum(~pred & ~y))
    fp = int(np.sum(pred & ~y))
    fn = int(np.sum(~pred & y))
    n = len(y)
    eps = 1e-7
    q = np.clip(prob, eps, 1 - eps)
    return {
        "n": n,
        "accuracy": (tp + tn) / n if n else None,
        "fpr": fp / (fp + tn) if fp + tn else None,
        "fnr": fn / (fn + tp) if fn + tp else None,
        "majority_accuracy": max(y.mean(), 1 - y.mean()) if n else None,
        "positive_rate": float(y.mean()) if n else None,
        "bce": float(-np.mean(y * np.log(q) + (~y) * np.log(1 - q))) if n else None,
        "auc": _auc(y, prob),
        "tp": tp,
        "tn": tn,
        "fp": fp,
        "fn": fn,
    }


def train(
    features: np.ndarray,
    labels: np.ndarray,
    cfg: TrainConfig,
    log: Callable[[str], None] | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Train on ``features`` (M, 21) and boolean ``labels`` (M,); returns the numpy
    parameters (float16 weights) and the metadata (split, metrics, history)."""
    torch = _torch()
    t_start = time.perf_counter()
    x_all = np.asarray(features, np.float64)
    y_all = np.asarray(labels, bool)
    if x_all.ndim != 2 or x_all.shape[1] != len(FEATURE_NAMES) or len(x_all) != len(y_all):
        raise ValueError(f"features must be (M, {len(FEATURE_NAMES)}) with M labels")
    tr, te = split(y_all, cfg.test_fraction, cfg.seed)
    if len(tr) == 0:
        raise DyngraspError("the motion-aware dataset is empty")
    mean = x_all[tr].mean(axis=0)
    std = x_all[tr].std(axis=0)
    std = np.where(std > 1e-6, std, 1.0)
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    x = torch.from_numpy(((x_all - mean) / std).astype(np.float32))
    y = torch.from_numpy(y_all.astype(np.float32))
    net = make_torch_net(x.shape[1], cfg.hidden)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    loss_fn = torch.nn.BCEWithLogitsLoss()
    rng = np.random.default_rng([cfg.seed, 11])
    history = []
    tr_t = torch.from_numpy(tr)
    for epoch in range(cfg.epochs):
        net.train()
        order = tr_t[torch.from_numpy(rng.permutation(len(tr)))]
        total = 0.0
        for b in range(0, len(tr), cfg.batch):
            idx = order[b : b + cfg.batch]
            loss = loss_fn(net(x[idx]), y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        if epoch == 0 or (epoch + 1) % 10 == 0 or epoch + 1 == cfg.epochs:
            history.append({"epoch": epoch + 1, "train_bce": total / len(tr)})
            if log is not None:
                log(f"epoch {epoch + 1}: train BCE {total / len(tr):.4f}")
    net.eval()
    params = net_params(net, mean, std)
    std_x = ((x_all - mean) / std).astype(np.float32)
    prob = 1.0 / (1.0 + np.exp(-mlp_forward(params, std_x)))
    meta = {
        "network": f"standardise -> Linear({cfg.hidden}) -> ReLU -> Linear({cfg.hidden}) -> "
        "ReLU -> Linear(1) -> sigmoid",
        "weights_dtype": "float16",
        "config": asdict(cfg),
        "n_train": len(tr),
        "n_test": len(te),
        "train_metrics": classification_metrics(y_all[tr], prob[tr]),
        "test_metrics": classification_metrics(y_all[te], prob[te]),
        "history": history,
        "train_seconds": round(time.perf_counter() - t_start, 2),
        "torch_version": torch.__version__,
    }
    assert set(params) == set(PARAM_NAMES)
    return params, meta
