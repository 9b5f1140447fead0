"""Reports of a results database: per protocol, Table I beside the paper's, the per-object
breakdown, the measured cycle times and Fig. 6; and beyond.md for the factor studies.

Rows are split by their protocol (:func:`dyngrasp.options.protocol_of`): each protocol of
:data:`dyngrasp.options.PROTOCOLS` with rows gets its own files, so protocols never mix.
Rows whose options depart from their protocol's preset belong to no Table I: they feed
beyond.md (:mod:`dyngrasp.bench.factors`).

A cell, keyed by (protocol, robot, method, scenario), has:

* ``success``: the fraction of its trials that succeeded, with its Wilson 95% score
  interval (``ci_low``, ``ci_high``);
* ``grasp_time_s`` (s, simulated): the mean over successful trials of the time the final
  approach started (the paper's dynamic grasping time);
* ``grasp_time_all_s`` (s, simulated): the paper's Table I metric, averaged over all
  trials: a success counts at its ``grasp_time_s``, a failure at its ``sim_time_s`` (the
  simulated time the trial ended);
* ``n``, the trials; ``n_timed``, those in ``grasp_time_all_s``;
* ``version``: the dyngrasp versions of its rows, sorted and joined by "+". A cell whose
  rows come from more than one version is marked (:func:`mixed_marker`) wherever shown.

Trials that did not run to a verdict (``failure_reason`` ``crashed`` or ``wall_limit``,
``sim_time_s`` 0) count in ``n`` and in ``success`` (as failures) but are kept out of both
time means.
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
from dyngrasp.files import atomic_write, atomic_write_text
from dyngrasp.options import PROTOCOLS, protocol_of

Z95 = 1.959963984540054

NO_VERDICT = frozenset({"crashed", "wall_limit"})
"""Failure reasons of trials that did not run to a verdict (nothing simulated)."""

DISTANCE_METHODS = ("rm", "reach", "motion", "baseline")
"""Fig. 6's methods: with reachability (``rm``, ``reach``, solid) and without (dashed)."""

WITH_REACHABILITY = frozenset({"rm", "reach"})

CLAIMS = (
    ("rm", ">=", "reach"),
    ("reach", ">", "motion"),
    ("motion", ">", "baseline"),
    ("rm", ">", "nopred"),
)
"""The paper's claims on its methods' success, as (a, relation, b): ``rm >= reach >
motion > baseline`` and ``nopred < rm``."""

TIME_TOLERANCE = 0.30
"""Relative tolerance of our all-trials grasp time against the paper's (fraction)."""

JSON_KEYS = ("success", "grasp_time_s", "grasp_time_all_s", "n", "version")
"""A cell's keys in :func:`report`'s return and ``dyngrasp report --json``."""


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def row_version(row: dict) -> str:
    """The dyngrasp version that ran ``row`` ("unknown" where it is not recorded)."""
    return str(row.get("version") or "unknown")


def trial_time_s(row: dict) -> float | None:
    """A trial's time in the all-trials mean (s, simulated): a success's ``grasp_time_s``
    (its ``sim_time_s`` if it has none), a failure's ``sim_time_s``; None for a trial
    that did not run to a verdict."""
    if row.get("failure_reason") in NO_VERDICT:
        return None
    if row["success"] and row.get("grasp_time_s") is not None:
        return float(row["grasp_time_s"])
    t = row.get("sim_time_s")
    return None if t is None else float(t)


def cell_of(rows: list[dict]) -> dict:
    """One cell of ``rows`` (at least one): success with its Wilson interval, both time
    means (s), n, n_timed, and the versions (``versions`` sorted, ``version`` joined)."""
    ok = [r for r in rows if r["success"]]
    lo, hi = wilson(len(ok), len(rows))
    times = [float(r["grasp_time_s"]) for r in ok if r.get("grasp_time_s") is not None]
    all_times = [t for t in map(trial_time_s, rows) if t is not None]
    versions = sorted({row_version(r) for r in rows})
    return {
        "success": len(ok) / len(rows),
        "grasp_time_s": float(np.mean(times)) if times else None,
        "grasp_time_all_s": float(np.mean(all_times)) if all_times else None,
        "n": len(rows),
        "n_timed": len(all_times),
        "ci_low": lo,
        "ci_high": hi,
        "version": "+".join(versions),
        "versions": versions,
    }


def summarise(rows: list[dict], keys: tuple[str, ...]) -> dict:
    """Nested dict over the values of ``keys`` (in order) -> :func:`cell_of` the rows."""
    groups: dict = defaultdict(list)
    for r in rows:
        groups[tuple(r[k] for k in keys)].append(r)
    out: dict = {}
    for key, rs in sorted(groups.items()):
        d = out
        for k in key[:-1]:
            d = d.setdefault(k, {})
        d[key[-1]] = cell_of(rs)
    return out


def mixed_marker(versions: list[str]) -> str:
    """The visible marker of a cell whose rows come from more than one version ("" if
    one)."""
    return f" ⚠ mixed versions {'+'.join(versions)}" if len(versions) > 1 else ""


def split_protocols(rows: list[dict]) -> dict[str, list[dict]]:
    """The rows of each protocol (:data:`PROTOCOLS` order, only those with rows); rows
    whose options depart from their protocol's preset are left out."""
    out: dict[str, list[dict]] = {}
    for r in rows:
        p = protocol_of(r.get("options"))
        if p is not None:
            out.setdefault(p, []).append(r)
    return {p: out[p] for p in PROTOCOLS if p in out}


def _versions_of(cells: list[dict]) -> list[str]:
    return sorted({v for c in cells for v in c["versions"]})


def _robot_cells(by_method: dict) -> list[dict]:
    return [c for cells in by_method.values() for c in cells.values()]


def _versions_line(versions: list[str]) -> str:
    if len(versions) > 1:
        return f"versions {', '.join(versions)}"
    return f"version {versions[0]}" if versions else "no rows"


def _s(t: float | None) -> str:
    return "–" if t is None else f"{t:.2f}s"


def _fmt_cell(c: dict | None, paper: tuple[float, float] | None) -> str:
    if c is None:
        return "–"
    s = (
        f"{c['success']:.3f} [{c['ci_low']:.2f},{c['ci_high']:.2f}], "
        f"{_s(c['grasp_time_s'])}, all {_s(c['grasp_time_all_s'])} (n={c['n']})"
    )
    if paper is not None:
        s += f"<br>paper {paper[0]:.3f}, all {paper[1]:.2f}s; Δ {c['success'] - paper[0]:+.3f}"
        if c["grasp_time_all_s"] is not None:
            s += f", all {c['grasp_time_all_s'] - paper[1]:+.2f}s"
    return s + mixed_marker(c["versions"])


def _method_order(cells_by_method: dict) -> list[str]:
    """The paper's row order, then any other methods."""
    known = [m for m in METHODS if m in cells_by_method]
    return known + sorted(m for m in cells_by_method if m not in METHODS)


def method_ordering(by_method: dict) -> list[tuple[str, float, int]]:
    """The Table I methods of one robot's table (method -> scenario -> cell) as (method,
    success averaged over its cells of the seven scenario columns, how many columns),
    best first (ties in the paper's row order)."""
    out = []
    for m in METHODS:
        rates = [by_method[m][s]["success"] for s in SCENARIOS if s in by_method.get(m, {})]
        if rates:
            out.append((m, float(np.mean(rates)), len(rates)))
    return sorted(out, key=lambda t: (-t[1], METHODS.index(t[0])))


def ordering_claims(ordering: list[tuple[str, float, int]]) -> list[tuple[str, bool]]:
    """Each of the paper's ordering claims (:data:`CLAIMS`) whose two methods are in
    ``ordering`` (:func:`method_ordering`), as ("a >= b", whether ours holds it)."""
    mean = {m: s for m, s, _ in ordering}
    out = []
    for a, rel, b in CLAIMS:
        if a in mean and b in mean:
            holds = mean[a] >= mean[b] if rel == ">=" else mean[a] > mean[b]
            out.append((f"{a} {rel} {b}", holds))
    return out


def paper_agreement(robot: str, by_method: dict, tolerance: float = TIME_TOLERANCE) -> dict:
    """Of one robot's cells (method -> scenario -> cell) that the paper's Table I has too:
    ``cells`` how many, ``success_inside`` how many have the paper's success inside our
    Wilson 95% interval, ``timed`` how many have our all-trials time, ``time_within`` how
    many of those are within ``tolerance`` (fraction) of the paper's time."""
    paper = PAPER_TABLE1.get(robot, {})
    out = {"cells": 0, "success_inside": 0, "timed": 0, "time_within": 0}
    for m, cells in by_method.items():
        for s, c in cells.items():
            p = paper.get(m, {}).get(s)
            if p is None:
                continue
            out["cells"] += 1
            out["success_inside"] += c["ci_low"] <= p[0] <= c["ci_high"]
            if c["grasp_time_all_s"] is not None:
                out["timed"] += 1
                out["time_within"] += abs(c["grasp_time_all_s"] - p[1]) <= tolerance * p[1]
    return out


def _ordering_markdown(robot: str, by_method: dict) -> list[str]:
    ordering = method_ordering(by_method)
    lines = []
    if ordering:
        paper = PAPER_TABLE1.get(robot, {})
        parts = []
        for m, s, k in ordering:
            cols = [paper[m][c][0] for c in SCENARIOS if c in by_method[m] and m in paper]
            ref = f", paper {np.mean(cols):.3f}" if cols else ""
            parts.append(f"{m} {s:.3f} ({k} col{'s' if k > 1 else ''}{ref})")
        claims = ", ".join(f"{c} {'yes' if ok else 'NO'}" for c, ok in ordering_claims(ordering))
        lines.append(
            "Method ordering (success averaged over each method's scenario columns present; "
            "the paper's over the same columns): " + ", ".join(parts) + "."
        )
        if claims:
            lines.append(f"The paper's claims here: {claims}.")
    a = paper_agreement(robot, by_method)
    if a["cells"]:
        lines.append(
            f"Beside the paper ({a['cells']} cells in both): its success inside our 95% "
            f"interval in {a['success_inside']} of {a['cells']}; our all-trials grasp time "
            f"within ±{TIME_TOLERANCE:.0%} of its time in {a['time_within']} of {a['timed']}."
        )
    return lines


def table1_markdown(table: dict) -> str:
    """Per robot: its versions, Table I (methods x scenarios) beside the paper's, the
    methods' ordering and the count of cells agreeing with the paper."""
    lines = []
    for robot in sorted(table):
        by_method = table[robot]
        lines.append(f"## {robot} ({_versions_line(_versions_of(_robot_cells(by_method)))})\n")
        lines.append("| method | " + " | ".join(SCENARIOS) + " |")
        lines.append("|---" * (len(SCENARIOS) + 1) + "|")
        for method in _method_order(by_method):
            cells = by_method[method]
            paper = PAPER_TABLE1.get(robot, {}).get(method, {})
            row = [_fmt_cell(cells.get(s), paper.get(s)) for s in SCENARIOS]
            lines.append(f"| {METHOD_LABELS.get(method, method)} | " + " | ".join(row) + " |")
        lines.append("")
        lines += [line + "\n" for line in _ordering_markdown(robot, by_method)]
    return "\n".join(lines)


def success_by_distance(
    rows: list[dict], bins: int = 5, methods: tuple[str, ...] = DISTANCE_METHODS
) -> dict[str, tuple[np.ndarray, dict[str, list[tuple[float | None, int]]]]]:
    """Per robot, from the rows of the linear scenario: the ``bins + 1`` edges (m) of
    equal bins over the range of the robot's distances r of the path from the base, and
    per method of ``methods`` present, each bin's (success rate or None, trials)."""
    lin = [r for r in rows if r["scenario"] == "linear"]
    out = {}
    for robot in sorted({r["robot"] for r in lin}):
        rr = [r for r in lin if r["robot"] == robot]
        d_all = [r["distance_m"] for r in rr]
        edges = np.linspace(min(d_all), max(d_all), bins + 1)
        per: dict[str, list[tuple[float | None, int]]] = {}
        for method in methods:
            mr = [r for r in rr if r["method"] == method]
            if not mr:
                continue
            d = np.array([r["distance_m"] for r in mr])
            s = np.array([bool(r["success"]) for r in mr], float)
            idx = np.clip(np.digitize(d, edges) - 1, 0, bins - 1)
            per[method] = [
                (float(s[idx == b].mean()) if np.any(idx == b) else None, int(np.sum(idx == b)))
                for b in range(bins)
            ]
        out[robot] = (edges, per)
    return out


def distance_markdown(rows: list[dict], bins: int = 5) -> str:
    """The section "Success by distance (linear)": per robot, the success of ``rm``,
    ``reach``, ``motion`` and ``baseline`` in ``bins`` bins of the distance (m)."""
    lines = [
        "## Success by distance (linear)",
        "",
        "Success (trials) per bin of the distance r of the path from the base; `rm` and "
        "`reach` use reachability, `motion` and `baseline` do not.",
        "",
    ]
    by_robot = success_by_distance(rows, bins)
    if not by_robot:
        return "\n".join([*lines, "No linear trials.", ""])
    for robot, (edges, per) in by_robot.items():
        lines += [f"### {robot}", ""]
        if not per:
            lines += [f"No linear trials of {', '.join(DISTANCE_METHODS)}.", ""]
            continue
        heads = [f"{edges[b]:.2f}–{edges[b + 1]:.2f} m" for b in range(bins)]
        lines += ["| method | " + " | ".join(heads) + " |", "|---" * (bins + 1) + "|"]
        for method, pts in per.items():
            cells = ["–" if s is None else f"{s:.2f} ({n})" for s, n in pts]
            lines.append(f"| {method} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def table1_document(protocol: str, rows: list[dict], table: dict) -> str:
    """table1_<protocol>.md: the header (protocol, versions, how to read a cell), Table I
    per robot (:func:`table1_markdown`) and the success by distance."""
    versions = sorted({row_version(r) for r in rows})
    mixed = sum(len(c["versions"]) > 1 for by_m in table.values() for c in _robot_cells(by_m))
    note = f" ⚠ {mixed} cell{'s mix' if mixed > 1 else ' mixes'} versions." if mixed else ""
    head = [
        f"# Table I, protocol `{protocol}`",
        "",
        f"Rows of protocol `{protocol}` only, {len(rows)} trials, {_versions_line(versions)}."
        + note,
        "",
        "A cell: success [Wilson 95%], mean grasp time over the successes, `all` the mean "
        "over all trials (a failure at the time its trial ended; the paper's metric), "
        "simulated s, and n; then the paper's success and time and our differences. Trials "
        "that crashed or hit the wall limit count as failures but in neither time.",
        "",
    ]
    return "\n".join(head) + "\n" + table1_markdown(table) + "\n" + distance_markdown(rows)


def table1_csv(table: dict, protocol: str) -> str:
    """Table I of one protocol as CSV, a line per cell, beside the paper's (times in s)."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(
        [
            "protocol",
            "robot",
            "method",
            "scenario",
            "version",
            "n",
            "n_timed",
            "success",
            "ci_low",
            "ci_high",
            "grasp_time_s",
            "grasp_time_all_s",
            "paper_success",
            "paper_grasp_time_s",
            "success_diff",
            "grasp_time_all_diff_s",
        ]
    )

    def num(v: float | None, fmt: str) -> str:
        return "" if v is None else format(v, fmt)

    for robot in sorted(table):
        for method in _method_order(table[robot]):
            cells = table[robot][method]
            for s in SCENARIOS:
                c = cells.get(s)
                if c is None:
                    continue
                p = PAPER_TABLE1.get(robot, {}).get(method, {}).get(s)
                gta = c["grasp_time_all_s"]
                w.writerow(
                    [
                        protocol,
                        robot,
                        method,
                        s,
                        c["version"],
                        c["n"],
                        c["n_timed"],
                        f"{c['success']:.4f}",
                        f"{c['ci_low']:.4f}",
                        f"{c['ci_high']:.4f}",
                        num(c["grasp_time_s"], ".3f"),
                        num(gta, ".3f"),
                        "" if p is None else p[0],
                        "" if p is None else p[1],
                        "" if p is None else f"{c['success'] - p[0]:+.4f}",
                        "" if p is None or gta is None else f"{gta - p[1]:+.3f}",
                    ]
                )
    return buf.getvalue()


def _by_cell(rows: list[dict], keep=None) -> list[tuple[tuple[str, str, str], list[dict]]]:
    """The rows (those ``keep`` accepts, default all) grouped by (robot, scenario, method),
    sorted by robot, then scenario in :data:`SCENARIOS` order, then method."""
    groups: dict = defaultdict(list)
    for r in rows:
        if keep is None or keep(r):
            groups[(r["robot"], r["scenario"], r["method"])].append(r)
    order = {s: i for i, s in enumerate(SCENARIOS)}
    return sorted(groups.items(), key=lambda kv: (kv[0][0], order.get(kv[0][1], 99), kv[0][2]))


def outcomes_markdown(rows: list[dict]) -> str:
    """Per robot, scenario and method: how the trials ended (each failure reason's count,
    ``ok`` the successes), how many started the final approach, how many were knocked
    over before it, the mean grasp switches and replans per trial, and the successes the
    original code's judgement would count (:func:`~dyngrasp.sim.judge.original_verdict`;
    "–" for rows without the target's rise): what a cell's success is made of."""
    from dyngrasp.sim.judge import original_verdict

    reasons = sorted({r["failure_reason"] or "ok" for r in rows}, key=lambda x: (x != "ok", x))
    lines = [
        "| robot | scenario | method | n | "
        + " | ".join(reasons)
        + " | approached | knocked over before | switches | replans | original verdict |",
        "|---" * (len(reasons) + 9) + "|",
    ]
    for (robot, scen, method), rs in _by_cell(rows):
        counts = [sum((r["failure_reason"] or "ok") == x for r in rs) for x in reasons]
        approached = sum(r["grasp_time_s"] is not None for r in rs)
        early = sum(r["failure_reason"] == "knocked_over" and r["grasp_time_s"] is None for r in rs)
        switches = np.mean([r.get("num_grasp_switches", 0) for r in rs])
        replans = np.mean([r.get("num_replans", 0) for r in rs])
        cells = [robot, scen, method, str(len(rs)), *map(str, counts)]
        verdicts = [original_verdict(r) for r in rs]
        original = "–" if None in verdicts else str(sum(verdicts))
        cells += [str(approached), str(early), f"{switches:.1f}", f"{replans:.1f}", original]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


#: Below this joint speed (rad/s) the arm counts as resting at its first touch.
RESTING_SPEED = 0.05
#: The columns of :func:`knock_overs_markdown`: what the arm did when it first touched.
TOUCH_KINDS = ("resting", "moving", "approaching", "no touch")


def touch_kind(row: dict) -> str | None:
    """What the arm did at its first touch of the target (:data:`TOUCH_KINDS`): the final
    approach's trajectory, any other while resting or moving, or "no touch" (the
    target fell without the open hand touching it); None for a row without the record."""
    if "first_touch" not in row:
        return None
    touch = row["first_touch"]
    if touch is None:
        return "no touch"
    if touch["status"] == "approaching":
        return "approaching"
    return "resting" if touch["speed"] < RESTING_SPEED else "moving"


def knock_overs_markdown(rows: list[dict]) -> str:
    """Per robot, scenario and method with knock-overs: how many, and what the arm did
    when it first touched the target with its hand open (:func:`touch_kind`); the
    latest cycle's status at that touch, counted, for those resting or moving. Rows
    without the record (older versions) are counted as "unrecorded"."""
    groups = _by_cell(rows, lambda r: r["failure_reason"] == "knocked_over")
    if not groups:
        return "No knock-overs.\n"
    lines = [
        "| robot | scenario | method | knocked over | "
        + " | ".join(TOUCH_KINDS)
        + " | unrecorded | latest status (resting or moving) |",
        "|---" * (len(TOUCH_KINDS) + 6) + "|",
    ]
    for (robot, scen, method), rs in groups:
        kinds = [touch_kind(r) for r in rs]
        latest: dict[str, int] = defaultdict(int)
        for r, k in zip(rs, kinds, strict=True):
            if k in ("resting", "moving"):
                latest[r["first_touch"]["latest"] or "none"] += 1
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(latest.items(), key=lambda kv: -kv[1]))
        cells = [robot, scen, method, str(len(rs)), *(str(kinds.count(k)) for k in TOUCH_KINDS)]
        cells += [str(kinds.count(None)), statuses or "–"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def per_object_markdown(rows: list[dict]) -> str:
    """Per robot, scenario, method and object: success, both grasp times (s), n, version."""
    t = summarise(rows, ("robot", "scenario", "method", "object"))
    lines = [
        "| robot | scenario | method | object | success | grasp time (s) | all trials (s) "
        "| n | version |",
        "|---" * 9 + "|",
    ]
    for robot, by_s in t.items():
        for scen, by_m in by_s.items():
            for method, by_o in by_m.items():
                for obj, c in by_o.items():
                    cells = [
                        robot,
                        scen,
                        method,
                        obj,
                        f"{c['success']:.3f}",
                        _s(c["grasp_time_s"]).rstrip("s"),
                        _s(c["grasp_time_all_s"]).rstrip("s"),
                        str(c["n"]),
                        c["version"] + mixed_marker(c["versions"]),
                    ]
                    lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def timing_markdown(rows: list[dict]) -> str:
    """Measured per-cycle wall times (ms) per robot and method: the median over trials of
    each trial's p50, the 99th percentile over trials of each trial's p99 and the
    largest cycle, for the whole cycle and for the motion plan; then, per part of a cycle
    (:data:`dyngrasp.pipeline.controller.CYCLE_PARTS`), the 99th percentile over trials
    of each trial's part p99 (rows that carry it); with the versions that ran them."""
    from dyngrasp.pipeline.controller import CYCLE_PARTS

    lines = [
        "| robot | method | cycle p50 (ms) | cycle p99 (ms) | cycle max (ms) | plan p50 (ms) "
        "| plan p99 (ms) | trials | version |",
        "|---" * 9 + "|",
    ]
    parts = [
        "",
        "Per part of a cycle: p99 over trials of each trial's p99 (ms).",
        "",
        "| robot | method | " + " | ".join(CYCLE_PARTS) + " | trials |",
        "|---" * (len(CYCLE_PARTS) + 3) + "|",
    ]
    groups: dict = defaultdict(list)
    for r in rows:
        if r.get("cycle_ms_p50") is not None:
            groups[(r["robot"], r["method"])].append(r)
    for (robot, method), rs in sorted(groups.items()):

        def stat(key: str, q: float, rs=rs) -> str:
            v = [r[key] for r in rs if r.get(key) is not None]
            return f"{np.percentile(v, q):.1f}" if v else "–"

        versions = sorted({row_version(r) for r in rs})
        cells = [
            robot,
            method,
            stat("cycle_ms_p50", 50),
            stat("cycle_ms_p99", 99),
            stat("cycle_ms_max", 100),
            stat("planner_ms_p50", 50),
            stat("planner_ms_p99", 99),
            str(len(rs)),
            "+".join(versions) + mixed_marker(versions),
        ]
        lines.append("| " + " | ".join(cells) + " |")
        by_part = [r["cycle_part_ms_p99"] for r in rs if r.get("cycle_part_ms_p99")]
        if by_part:
            p99 = [
                f"{np.percentile([b.get(k, 0.0) for b in by_part], 99):.1f}" for k in CYCLE_PARTS
            ]
            parts.append(f"| {robot} | {method} | " + " | ".join(p99) + f" | {len(by_part)} |")
    if len(parts) > 5:
        lines += parts
    return "\n".join(lines) + "\n"


def fig6(rows: list[dict], png: Path, bins: int = 5, protocol: str | None = None) -> None:
    """Fig. 6: success rate vs distance r (m) of the linear path from the base, with
    reachability (``rm``, ``reach``: solid) and without (``motion``, ``baseline``:
    dashed), a panel per robot (:func:`success_by_distance`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_robot = success_by_distance(rows, bins) or {"ur5": (np.zeros(bins + 1), {})}
    fig, axes = plt.subplots(1, len(by_robot), figsize=(5 * len(by_robot), 4), squeeze=False)
    for ax, (robot, (edges, per)) in zip(axes[0], by_robot.items(), strict=True):
        centres = 0.5 * (edges[1:] + edges[:-1])
        for method, pts in per.items():
            rate = [np.nan if s is None else s for s, _ in pts]
            style = "-" if method in WITH_REACHABILITY else "--"
            ax.plot(centres, rate, style, marker="o", label=METHOD_LABELS.get(method, method))
        where = f", {protocol}" if protocol else ""
        ax.set_title(f"{robot}: success vs distance (linear{where})")
        ax.set_xlabel("distance r of the path from the base (m)")
        ax.set_ylabel("success rate")
        ax.set_ylim(0, 1.05)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=8)
    fig.tight_layout()
    try:
        atomic_write(png, lambda tmp: fig.savefig(tmp, dpi=110, format="png"), ".tmp.png")
    finally:
        plt.close(fig)


def write_protocol(out: Path, protocol: str, rows: list[dict], table: dict) -> list[Path]:
    """Write one protocol's table1_<p>.md, table1_<p>.csv, per_object_<p>.md,
    outcomes_<p>.md, timing_<p>.md and fig6_<p>.png into ``out``; returns their paths."""
    files = {
        "table1": out / f"table1_{protocol}.md",
        "csv": out / f"table1_{protocol}.csv",
        "per_object": out / f"per_object_{protocol}.md",
        "outcomes": out / f"outcomes_{protocol}.md",
        "timing": out / f"timing_{protocol}.md",
        "fig6": out / f"fig6_{protocol}.png",
    }
    versions = _versions_line(sorted({row_version(r) for r in rows}))
    atomic_write_text(files["table1"], table1_document(protocol, rows, table))
    atomic_write_text(files["csv"], table1_csv(table, protocol))
    atomic_write_text(
        files["per_object"],
        f"# Per object, protocol `{protocol}` ({versions})\n\n" + per_object_markdown(rows),
    )
    atomic_write_text(
        files["outcomes"],
        f"# How the trials ended, protocol `{protocol}` ({versions})\n\n"
        + outcomes_markdown(rows)
        + "\n## Knock-overs: what the arm did when it first touched the target\n\n"
        + knock_overs_markdown(rows),
    )
    atomic_write_text(
        files["timing"],
        f"# Measured cycle times (wall clock, this machine), protocol `{protocol}`\n\n"
        + timing_markdown(rows),
    )
    fig6(rows, files["fig6"], protocol=protocol)
    return list(files.values())


def load_rows(db: str) -> list[dict]:
    """Every result row of the database ``db``, opened read-only; DyngraspError if it is
    missing, not a dyngrasp results database, damaged, or has no rows
    (:meth:`ResultStore.open_readonly`)."""
    store = ResultStore.open_readonly(db)
    try:
        return store.results()
    finally:
        store.close()


def _json_table(table: dict) -> dict:
    return {
        robot: {
            method: {s: {k: c[k] for k in JSON_KEYS} for s, c in cells.items()}
            for method, cells in by_m.items()
        }
        for robot, by_m in table.items()
    }


def write_report(db: str, out_dir: str | None = None) -> tuple[dict, list[Path]]:
    """The report of ``db``: with ``out_dir``, each protocol's files (:func:`write_protocol`)
    and beyond.md with its plots from the rows off their protocol's preset
    (:func:`dyngrasp.bench.factors.write_beyond`) written there. Returns Table I per
    protocol, {protocol: {robot: {method: {scenario: {success, grasp_time_s,
    grasp_time_all_s, n, version}}}}} (times in s), and the paths written."""
    from dyngrasp.bench.factors import write_beyond

    every = load_rows(db)
    groups = split_protocols(every)
    tables = {p: summarise(rs, ("robot", "method", "scenario")) for p, rs in groups.items()}
    written: list[Path] = []
    if out_dir:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        for p, rs in groups.items():
            written += write_protocol(out, p, rs, tables[p])
        written += write_beyond(every, out)
    return {p: _json_table(t) for p, t in tables.items()}, written


def report(db: str, out_dir: str | None = None) -> dict:
    """:func:`write_report`'s Table I per protocol (the files written into ``out_dir``
    if given)."""
    return write_report(db, out_dir)[0]
