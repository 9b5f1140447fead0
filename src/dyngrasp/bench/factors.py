"""Beyond the protocols: success against conveyor speed, pose noise, sensor latency and
cycle time, from the rows of a results database whose options depart from their
protocol's preset (:func:`dyngrasp.options.protocol_of` None: the factor studies).

Each row keeps the trial options that ran it (``options`` in its JSON, absent ones at
their protocol's preset: :mod:`dyngrasp.options`). A curve varies one factor off the
default protocol (``dyngrasp``) with every other option at its preset; the default
protocol's rows are the curve's point at the preset value, so its Table I trials serve
there too. Rows departing from another protocol, in more than one factor, or in no
factor here are on no curve (beyond.md counts them). Curves are drawn for the linear
scenario, per robot and method, with Wilson 95% intervals.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dyngrasp.bench.report import mixed_marker, summarise
from dyngrasp.files import atomic_write, atomic_write_text
from dyngrasp.options import (
    PROTOCOLS,
    defaults,
    departures,
    option,
    preset,
    protocol_name,
    protocol_of,
)

DEFAULT_PROTOCOL: str = option("protocol").default
"""The protocol the curves vary from, and whose rows are their point at the preset."""


def base_protocol(row: dict) -> str:
    """The protocol ``row``'s options name (absent: the default), departures or not."""
    return str(protocol_name(row.get("options")))


def options_of(row: dict) -> dict:
    """The row's trial options with every absent one at its protocol's preset (at the
    defaults for a protocol this version does not know)."""
    name = base_protocol(row)
    base = preset(name) if name in PROTOCOLS else defaults()
    return {**base, **(row.get("options") or {})}


def differs(row: dict) -> set[str]:
    """The options in which ``row`` departs from its protocol's preset."""
    return departures(row.get("options"))


def runs_default_protocol(row: dict) -> bool:
    """Whether ``row`` ran the default protocol's preset (``dyngrasp``, no departure):
    a Table I row of that protocol."""
    return protocol_of(row.get("options")) == DEFAULT_PROTOCOL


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


def factor_rows(rows: list[dict], f: Factor, scenario: str = "linear") -> list[dict]:
    """The rows of ``scenario`` that depart from the default protocol in ``f``'s options
    only (and in at least one)."""
    return [
        r
        for r in rows
        if r["scenario"] == scenario
        and base_protocol(r) == DEFAULT_PROTOCOL
        and differs(r)
        and differs(r) <= f.keys
    ]


def curves(rows: list[dict], scenario: str = "linear") -> dict:
    """{factor: {robot: {method: [(x, success, ci_low, ci_high, n, grasp_time_s,
    versions)]}}}, each curve sorted by x, from the rows that vary only that factor off
    the default protocol, with that protocol's rows (not for the measured cycle time) at
    the preset value; grasp_time_s the mean over successes (s), versions the point's
    rows' versions, sorted."""
    out: dict = {}
    for f in FACTORS:
        chosen = factor_rows(rows, f, scenario)
        if not chosen:
            continue
        methods = {(r["robot"], r["method"]) for r in chosen}
        if f.name != "cycle_time":
            chosen += [
                r
                for r in rows
                if r["scenario"] == scenario
                and runs_default_protocol(r)
                and (r["robot"], r["method"]) in methods
            ]
        by: dict = {}
        for r in chosen:
            by.setdefault((r["robot"], r["method"], _group(f, r)), []).append(r)
        for (robot, method, x), rs in sorted(by.items()):
            if f.name == "cycle_time":
                x = float(np.median([f.x(r) for r in rs]))
            c = summarise(rs, ("robot",))[robot]
            point = (x, c["success"], c["ci_low"], c["ci_high"], c["n"], c["grasp_time_s"])
            point += (c["versions"],)
            out.setdefault(f.name, {}).setdefault(robot, {}).setdefault(method, []).append(point)
    return out


def off_curves(rows: list[dict], scenario: str = "linear") -> int:
    """How many of ``rows`` depart from their protocol's preset but are on no curve of
    :func:`curves`."""
    on = {id(r) for f in FACTORS for r in factor_rows(rows, f, scenario)}
    return sum(1 for r in rows if differs(r) and id(r) not in on)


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
            "| robot | method | x | success [95% CI] | grasp time (s) | n | version |",
            "|---" * 7 + "|",
        ]
        for robot, by_m in c[f.name].items():
            for method, pts in by_m.items():
                for x, s, lo, hi, n, gt, v in pts:
                    g = "–" if gt is None else f"{gt:.2f}"
                    rate = f"{s:.3f} [{lo:.2f}, {hi:.2f}]"
                    ver = "+".join(v) + mixed_marker(v)
                    lines.append(f"| {robot} | {method} | {x:.3g} | {rate} | {g} | {n} | {ver} |")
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
        try:
            save = fig.savefig
            atomic_write(png, lambda tmp, save=save: save(tmp, dpi=110, format="png"), ".tmp.png")
        finally:
            plt.close(fig)
        written.append(png)
    return written


def write_beyond(rows: list[dict], out: Path) -> list[Path]:
    """Write beyond.md and the success_vs_*.png plots into ``out`` when ``rows`` hold a
    curve (:func:`curves`); returns the paths written."""
    c = curves(rows)
    if not c:
        return []
    md = out / "beyond.md"
    head = (
        "# Beyond the protocols\n\n"
        f"Rows whose options depart from the `{DEFAULT_PROTOCOL}` protocol in one factor, "
        "beside that protocol's rows; grasp time: the mean over successes (simulated s). "
        f"Rows off their protocol's preset on no curve here: {off_curves(rows)}.\n\n"
    )
    atomic_write_text(md, head + beyond_markdown(c))
    return [md, *beyond_plots(c, out)]
