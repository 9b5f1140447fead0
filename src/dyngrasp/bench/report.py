"""Reports of a results database: Table I beside the paper's, per-object breakdown, Fig. 6.

Success rates carry Wilson 95% score intervals; grasp times are the mean over successful
trials (the paper's dynamic grasping time: simulated time until the final approach).
"""

from __future__ import annotations

import csv
import io
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from dyngrasp.bench.paper import METHOD_LABELS, METHODS, PAPER_TABLE1, SCENARIOS
from dyngrasp.bench.store import ResultStore
from dyngrasp.errors import DyngraspError
from dyngrasp.files import atomic_write_text

Z95 = 1.959963984540054


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarise(rows: list[dict], keys: tuple[str, ...]) -> dict:
    """Nested dict keys -> {success, grasp_time_s, n, ci_low, ci_high}."""
    groups: dict = defaultdict(list)
    for r in rows:
        groups[tuple(r[k] for k in keys)].append(r)
    out: dict = {}
    for key, rs in sorted(groups.items()):
        ok = [r for r in rs if r["success"]]
        lo, hi = wilson(len(ok), len(rs))
        times = [r["grasp_time_s"] for r in ok if r["grasp_time_s"] is not None]
        cell = {
            "success": len(ok) / len(rs),
            "grasp_time_s": float(np.mean(times)) if times else None,
            "n": len(rs),
            "ci_low": lo,
            "ci_high": hi,
        }
        d = out
        for k in key[:-1]:
            d = d.setdefault(k, {})
        d[key[-1]] = cell
    return out


def _fmt_cell(c: dict | None, paper: tuple[float, float] | None) -> str:
    if c is None:
        return "–"
    t = f"{c['grasp_time_s']:.2f}s" if c["grasp_time_s"] is not None else "–"
    s = f"{c['success']:.3f} [{c['ci_low']:.2f},{c['ci_high']:.2f}], {t} (n={c['n']})"
    if paper is not None:
        s += f"<br>paper {paper[0]:.3f}, {paper[1]:.2f}s; Δ {c['success'] - paper[0]:+.3f}"
    return s


def _method_order(cells_by_method: dict) -> list[str]:
    """The paper's row order, then any other methods."""
    known = [m for m in METHODS if m in cells_by_method]
    return known + sorted(m for m in cells_by_method if m not in METHODS)


def table1_markdown(table: dict) -> str:
    lines = []
    for robot in sorted(table):
        lines.append(f"### {robot}\n")
        lines.append("| method | " + " | ".join(SCENARIOS) + " |")
        lines.append("|---" * (len(SCENARIOS) + 1) + "|")
        for method in _method_order(table[robot]):
            cells = table[robot][method]
            paper = PAPER_TABLE1.get(robot, {}).get(method, {})
            row = [_fmt_cell(cells.get(s), paper.get(s)) for s in SCENARIOS]
            lines.append(f"| {METHOD_LABELS.get(method, method)} | " + " | ".join(row) + " |")
        lines.append("")
    return "\n".join(lines)


def table1_csv(table: dict) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(
        [
            "robot",
            "method",
            "scenario",
            "n",
            "success",
            "ci_low",
            "ci_high",
            "grasp_time_s",
            "paper_success",
            "paper_grasp_time_s",
            "success_diff",
        ]
    )
    for robot in sorted(table):
        for method, cells in table[robot].items():
            for s in SCENARIOS:
                c = cells.get(s)
                if c is None:
                    continue
                p = PAPER_TABLE1.get(robot, {}).get(method, {}).get(s)
                w.writerow(
                    [
                        robot,
                        method,
                        s,
                        c["n"],
                        f"{c['success']:.4f}",
                        f"{c['ci_low']:.4f}",
                        f"{c['ci_high']:.4f}",
                        "" if c["grasp_time_s"] is None else f"{c['grasp_time_s']:.3f}",
                        "" if p is None else p[0],
                        "" if p is None else p[1],
                        "" if p is None else f"{c['success'] - p[0]:+.4f}",
                    ]
                )
    return buf.getvalue()


def per_object_markdown(rows: list[dict]) -> str:
    t = summarise(rows, ("robot", "scenario", "method", "object"))
    lines = [
        "| robot | scenario | method | object | success | grasp time (s) | n |",
        "|---" * 7 + "|",
    ]
    for robot, by_s in t.items():
        for scen, by_m in by_s.items():
            for method, by_o in by_m.items():
                for obj, c in by_o.items():
                    gt = "–" if c["grasp_time_s"] is None else f"{c['grasp_time_s']:.2f}"
                    cells = [robot, scen, method, obj, f"{c['success']:.3f}", gt, str(c["n"])]
                    lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def timing_markdown(rows: list[dict]) -> str:
    """Measured per-cycle wall times (ms) per robot and method: the median over trials of
    each trial's p50, and the 99th percentile over trials of each trial's p99, for the
    whole cycle and for the motion plan."""
    lines = [
        "| robot | method | cycle p50 (ms) | cycle p99 (ms) | plan p50 (ms) | plan p99 (ms) "
        "| trials |",
        "|---" * 7 + "|",
    ]
    groups: dict = defaultdict(list)
    for r in rows:
        if r.get("cycle_ms_p50") is not None:
            groups[(r["robot"], r["method"])].append(r)
    for (robot, method), rs in sorted(groups.items()):

        def stat(key: str, q: float, rs=rs) -> str:
            v = [r[key] for r in rs if r.get(key) is not None]
            return f"{np.percentile(v, q):.1f}" if v else "–"

        cells = [
            robot,
            method,
            stat("cycle_ms_p50", 50),
            stat("cycle_ms_p99", 99),
            stat("planner_ms_p50", 50),
            stat("planner_ms_p99", 99),
            str(len(rs)),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def fig6(rows: list[dict], png: Path, bins: int = 5) -> None:
    """Success rate vs distance r of the linear path from the base, with and without
    reachability (``rm`` / ``reach`` against ``baseline`` / ``motion``), per robot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lin = [r for r in rows if r["scenario"] == "linear"]
    robots = sorted({r["robot"] for r in lin}) or ["ur5"]
    fig, axes = plt.subplots(1, len(robots), figsize=(5 * len(robots), 4), squeeze=False)
    for ax, robot in zip(axes[0], robots, strict=True):
        rr = [r for r in lin if r["robot"] == robot]
        if rr:
            edges = np.linspace(
                min(r["distance_m"] for r in rr), max(r["distance_m"] for r in rr), bins + 1
            )
            centres = 0.5 * (edges[1:] + edges[:-1])
            for method in ("rm", "reach", "motion", "baseline"):
                mr = [r for r in rr if r["method"] == method]
                if not mr:
                    continue
                d = np.array([r["distance_m"] for r in mr])
                s = np.array([r["success"] for r in mr], float)
                idx = np.clip(np.digitize(d, edges) - 1, 0, bins - 1)
                rate = [s[idx == b].mean() if np.any(idx == b) else np.nan for b in range(bins)]
                style = "-" if method in ("rm", "reach") else "--"
                ax.plot(centres, rate, style, marker="o", label=METHOD_LABELS.get(method, method))
        ax.set_title(f"{robot}: success vs distance (linear)")
        ax.set_xlabel("distance r of the path from the base (m)")
        ax.set_ylabel("success rate")
        ax.set_ylim(0, 1.05)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=8)
    fig.tight_layout()
    tmp = png.with_name(f".{png.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(png)


def report(db: str, out_dir: str | None = None) -> dict:
    """Write table1.md, table1.csv, per_object.md, timing.md and fig6.png into ``out_dir``
    (if given),
    from the trials of the paper's protocol, and beyond.md with its plots from the others
    (:mod:`dyngrasp.bench.factors`); return Table I as
    {robot: {method: {scenario: {success, grasp_time_s, n}}}}."""
    if not Path(db).exists():
        raise DyngraspError(f"no results database {db}: run `dyngrasp bench ... --db {db}` first")
    from dyngrasp.bench.factors import is_paper_protocol, write_beyond

    store = ResultStore(db)
    try:
        every = store.results()
    finally:
        store.close()
    rows = [r for r in every if is_paper_protocol(r)]
    full = summarise(rows, ("robot", "method", "scenario"))
    if out_dir:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "table1.md", "# Table I\n\n" + table1_markdown(full))
        atomic_write_text(out / "table1.csv", table1_csv(full))
        atomic_write_text(out / "per_object.md", "# Per object\n\n" + per_object_markdown(rows))
        atomic_write_text(
            out / "timing.md",
            "# Measured cycle times (wall clock, this machine)\n\n" + timing_markdown(rows),
        )
        fig6(rows, out / "fig6.png")
        write_beyond(every, out)
    return {
        robot: {
            method: {
                s: {k: c[k] for k in ("success", "grasp_time_s", "n")} for s, c in cells.items()
            }
            for method, cells in by_m.items()
        }
        for robot, by_m in full.items()
    }
