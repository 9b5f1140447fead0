"""Two sweeps on the same task lines, trial by trial: what a change did to the outcomes.

A fidelity check of a change (to the physics, the controller) runs one sweep before and
one after on the same tasks; :func:`compare` pairs their rows by task and method and
counts, per cell (robot, scenario, method), the trials each run grasped, those gained and
lost, those identical in success, failure reason and grasp time, and the mean grasp-time
difference where both grasped. Over all pairs, an exact two-sided sign test on gained
against lost says whether the change moved success beyond chance (McNemar's test). Both
runs' simulated/wall ratios are summed over their paired trials (compare them only when
the two ran side by side on one machine).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import asdict, dataclass

from dyngrasp.errors import DyngraspError

#: The fields that identify a task line in a result row (with the method, a trial).
TASK_KEYS = (
    "robot",
    "scenario",
    "object",
    "seed",
    "distance_m",
    "theta_deg",
    "speed_mps",
    "length_m",
    "z_start_m",
    "z_end_m",
    "object_yaw_rad",
)


@dataclass(frozen=True)
class PairedCell:
    """One cell's paired trials: ``old`` / ``new`` successes of ``n``; ``gained`` and
    ``lost``: trials the new run grasped and the old did not, and the reverse;
    ``identical``: the same success, failure reason and grasp time;
    ``grasp_time_diff_s``: the mean new - old grasp time over the trials both grasped
    (None if none)."""

    robot: str
    scenario: str
    method: str
    n: int
    old: int
    new: int
    gained: int
    lost: int
    identical: int
    grasp_time_diff_s: float | None


def _trial_key(row: dict) -> tuple:
    return (*(row.get(k) for k in TASK_KEYS), row["method"])


def pair_rows(old: list[dict], new: list[dict]) -> list[tuple[dict, dict]]:
    """The (old, new) rows of the same task and method, in ``new``'s order."""
    by_key = {_trial_key(r): r for r in old}
    return [(by_key[k], r) for r in new if (k := _trial_key(r)) in by_key]


def sign_test_p(gained: int, lost: int) -> float:
    """Exact two-sided p-value of ``gained`` against ``lost`` under no change (each
    discordant pair either way with probability 1/2); 1.0 for no discordant pair."""
    n = gained + lost
    if n == 0:
        return 1.0
    k = min(gained, lost)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2**n
    return min(1.0, 2 * tail)


def _same(a: dict, b: dict) -> bool:
    return (
        a["success"] == b["success"]
        and a["failure_reason"] == b["failure_reason"]
        and a["grasp_time_s"] == b["grasp_time_s"]
    )


def paired_cells(pairs: list[tuple[dict, dict]]) -> list[PairedCell]:
    """One :class:`PairedCell` per (robot, scenario, method), sorted."""
    groups: dict[tuple[str, str, str], list[tuple[dict, dict]]] = defaultdict(list)
    for a, b in pairs:
        groups[(b["robot"], b["scenario"], b["method"])].append((a, b))
    cells = []
    for (robot, scenario, method), ps in sorted(groups.items()):
        both = [
            b["grasp_time_s"] - a["grasp_time_s"] for a, b in ps if a["success"] and b["success"]
        ]
        cells.append(
            PairedCell(
                robot,
                scenario,
                method,
                n=len(ps),
                old=sum(bool(a["success"]) for a, _ in ps),
                new=sum(bool(b["success"]) for _, b in ps),
                gained=sum(bool(b["success"] and not a["success"]) for a, b in ps),
                lost=sum(bool(a["success"] and not b["success"]) for a, b in ps),
                identical=sum(_same(a, b) for a, b in ps),
                grasp_time_diff_s=round(sum(both) / len(both), 3) if both else None,
            )
        )
    return cells


def _sim_per_wall(rows: list[dict]) -> float | None:
    wall = sum(r["wall_s"] or 0.0 for r in rows)
    return round(sum(r["sim_time_s"] for r in rows) / wall, 2) if wall else None


def compare(old: list[dict], new: list[dict]) -> dict:
    """The paired comparison of two sweeps' rows: ``cells`` (:class:`PairedCell` as
    dicts) and ``total`` (n, old, new, gained, lost, identical, the sign test's ``p``,
    and each run's simulated/wall over the paired trials). DyngraspError when the two
    share no trial."""
    pairs = pair_rows(old, new)
    if not pairs:
        raise DyngraspError(
            "the two databases share no trial (task line and method): compare sweeps run "
            "with the same --robot/--scenario/--object/--trials or task file"
        )
    cells = paired_cells(pairs)
    total = {
        k: sum(getattr(c, k) for c in cells)
        for k in ("n", "old", "new", "gained", "lost", "identical")
    }
    total["p"] = round(sign_test_p(total["gained"], total["lost"]), 4)
    total["old_sim_per_wall"] = _sim_per_wall([a for a, _ in pairs])
    total["new_sim_per_wall"] = _sim_per_wall([b for _, b in pairs])
    return {"cells": [asdict(c) for c in cells], "total": total}


def compare_markdown(result: dict, old_label: str = "old", new_label: str = "new") -> str:
    """The comparison as a Markdown table per cell and a closing line for all pairs."""
    lines = [
        f"| robot | scenario | method | n | {old_label} | {new_label} | gained | lost | "
        "identical | grasp time new - old (s, both grasped) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in result["cells"]:
        dt = "-" if c["grasp_time_diff_s"] is None else f"{c['grasp_time_diff_s']:+.3f}"
        lines.append(
            f"| {c['robot']} | {c['scenario']} | {c['method']} | {c['n']} | {c['old']} | "
            f"{c['new']} | {c['gained']} | {c['lost']} | {c['identical']} | {dt} |"
        )
    t = result["total"]
    lines += [
        "",
        f"In all: {t['n']} paired trials, {t['old']} successes {old_label} and {t['new']} "
        f"{new_label}, {t['gained']} gained and {t['lost']} lost (sign test p = {t['p']}), "
        f"{t['identical']} identical in success, failure reason and grasp time. "
        f"Simulated/wall over these trials: {old_label} {t['old_sim_per_wall']}, "
        f"{new_label} {t['new_sim_per_wall']}.",
    ]
    return "\n".join(lines) + "\n"
