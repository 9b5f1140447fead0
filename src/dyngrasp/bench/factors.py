"""Beyond the paper's protocol: success against conveyor speed, pose noise, sensor latency
and cycle time, from the rows of a results database that ran with non-default options.

Each row keeps the trial options that ran it (``options`` in its JSON, absent ones at
their defaults: :mod:`dyngrasp.options`). A curve varies one factor with every other at
its default; the default protocol (Table I's) is the curve's point at the default value,
so the trials of Table I serve there too. Curves are drawn for the linear scenario, per
robot and method, with Wilson 95% intervals.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dyngrasp.bench.report import summarise, wilson
from dyngrasp.files import atomic_write_text
from dyngrasp.options import defaults, departures


def options_of(row: dict) -> dict:
    """The row's trial options with every absent one at its default."""
    return {**defaults(), **(row.get("options") or {})}


def differs(row: dict) -> set[str]:
    """The options in which ``row`` departs from the default protocol (Table I's)."""
    return departures(row.get("options"))


def is_paper_protocol(row: dict) -> bool:
    return not differs(row)


@dataclass(frozen=True)
class Factor:
    """One varied factor: the options it may change, how to read its x from a row, label."""

    name: str
    keys: frozenset[str]
    label: str

    def x(self, row: dict) -> float:
        o = options_of(row)
        if self.name == "cycle_time":
            # the controller's measured cycle (ms) as charged: wall time x clock scale
            if o["clock"] != "measured":
                return float("nan")
            return float(row.get("cycle_ms_p50") or 0.0) * float(o["clock_scale"])
        return float(o[next(iter(self.keys))])


FACTORS = (
    Factor("speed", frozenset({"speed_scale"}), "conveyor speed (x the paper's)"),
    Factor("noise_mm", frozenset({"pose_noise_mm"}), "pose noise, position (mm, std per axis)"),
    Factor("noise_deg", frozenset({"pose_noise_deg"}), "pose noise, rotation (deg, std per axis)"),
    Factor("latency", frozenset({"pose_latency_ms"}), "pose latency (ms)"),
    Factor("cycle_time", frozenset({"clock", "clock_scale"}), "measured cycle time p50 (ms)"),
)


def curves(rows: list[dict], scenario: str = "linear") -> dict:
    """{factor: {robot: {method: [(x, success, ci_low, ci_high, n, grasp_time_s)]}}}, each
    curve sorted by x, from rows that vary only that factor (or none)."""
    out: dict = {}
    for f in FACTORS:
        chosen = [
            r for r in rows if r["scenario"] == scenario and differs(r) <= f.keys and differs(r)
        ]
        if not chosen:
            continue
        methods = {(r["robot"], r["method"]) for r in chosen}
        if f.name != "cycle_time":
            chosen += [
                r
                for r in rows
                if r["scenario"] == scenario
                and is_paper_protocol(r)
                and (r["robot"], r["method"]) in methods
            ]
        by: dict = {}
        for r in chosen:
            by.setdefault((r["robot"], r["method"], _group(f, r)), []).append(r)
        for (robot, method, x), rs in sorted(by.items()):
            if f.name == "cycle_time":
                x = float(np.median([f.x(r) for r in rs]))
            cell = summarise(rs, ("robot",))[robot]
            ok = sum(bool(r["success"]) for r in rs)
            lo, hi = wilson(ok, len(rs))
            point = (x, cell["success"], lo, hi, len(rs), cell["grasp_time_s"])
            out.setdefault(f.name, {}).setdefault(robot, {}).setdefault(method, []).append(point)
    return out


def _group(f: Factor, row: dict) -> float:
    """The curve point of a row: the factor's value; for the measured cycle time, which
    varies per trial, the clock scale (the point's x is then the median cycle time)."""
    return float(options_of(row)["clock_scale"]) if f.name == "cycle_time" else f.x(row)


def beyond_markdown(c: dict) -> str:
    lines = []
    for f in FACTORS:
        if f.name not in c:
            continue
        lines += [f"## Success vs {f.label}", ""]
        lines += [
            "| robot | method | x | success [95% CI] | grasp time (s) | n |",
            "|---" * 6 + "|",
        ]
        for robot, by_m in c[f.name].items():
            for method, pts in by_m.items():
                for x, s, lo, hi, n, gt in pts:
                    g = "–" if gt is None else f"{gt:.2f}"
                    rate = f"{s:.3f} [{lo:.2f}, {hi:.2f}]"
                    lines.append(f"| {robot} | {method} | {x:.3g} | {rate} | {g} | {n} |")
        lines.append("")
    return "\n".join(lines)


def beyond_plots(c: dict, out: Path) -> list[Path]:
    """One PNG per factor: success vs the factor, a line per robot and method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for f in FACTORS:
        if f.name not in c:
            continue
        fig, ax = plt.subplots(figsize=(5.5, 4))
        for robot, by_m in c[f.name].items():
            for method, pts in by_m.items():
                xs = [p[0] for p in pts]
                ys = [p[1] for p in pts]
                err = [[p[1] - p[2] for p in pts], [p[3] - p[1] for p in pts]]
                ax.errorbar(xs, ys, yerr=err, marker="o", capsize=3, label=f"{robot} {method}")
        ax.set_xlabel(f.label)
        ax.set_ylabel("success rate (linear)")
        ax.set_ylim(0, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        png = out / f"success_vs_{f.name}.png"
        tmp = png.with_name(f".{png.name}.tmp.png")
        fig.savefig(tmp, dpi=110)
        plt.close(fig)
        tmp.replace(png)
        written.append(png)
    return written


def write_beyond(rows: list[dict], out: Path) -> dict:
    """Write beyond.md and the success_vs_*.png plots into ``out`` when ``rows`` hold any
    trial off the paper's protocol; returns the curves."""
    c = curves(rows)
    if c:
        atomic_write_text(
            out / "beyond.md", "# Beyond the paper's protocol\n\n" + beyond_markdown(c)
        )
        beyond_plots(c, out)
    return c
