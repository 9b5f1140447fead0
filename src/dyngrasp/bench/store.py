"""SQLite store of trial results: one row per trial, committed as each trial ends.

A trial's ``trial_id`` is derived from what defines it (the task line, the method and the
trial options), so a rerun of the same sweep finds the finished trials and skips them.
Rows are only ever inserted whole (one transaction per trial, ``INSERT OR IGNORE``), so an
interrupted sweep loses at most the trials in flight and never writes a row twice.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
from collections.abc import Iterable
from pathlib import Path

from dyngrasp.errors import DyngraspError

#: Columns besides the JSON of the whole result, for querying.
COLUMNS = (
    "trial_id TEXT PRIMARY KEY",
    "robot TEXT",
    "scenario TEXT",
    "object TEXT",
    "method TEXT",
    "task_index INTEGER",
    "distance_m REAL",
    "success INTEGER",
    "grasp_time_s REAL",
    "sim_time_s REAL",
    "wall_s REAL",
    "failure_reason TEXT",
    "result TEXT",
)


def trial_id(task: dict, method: str, options: dict) -> str:
    """A stable id of one trial from its task line, method and options."""
    key = json.dumps({"task": task, "method": method, "options": options}, sort_keys=True)
    return hashlib.sha1(key.encode()).hexdigest()[:20]


class ResultStore:
    """Results of a sweep in the SQLite file ``path`` (created on first use)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise DyngraspError(
                f"cannot create {path}: directory {self.path.parent} does not exist"
            )
        try:
            self.db = sqlite3.connect(self.path, timeout=30.0)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute(f"CREATE TABLE IF NOT EXISTS trials ({', '.join(COLUMNS)})")
            self.db.commit()
        except sqlite3.DatabaseError as e:
            raise DyngraspError(f"{path} is not a dyngrasp results database: {e}") from None

    def finished_ids(self) -> set[str]:
        return {row[0] for row in self.db.execute("SELECT trial_id FROM trials")}

    def add(self, tid: str, task_index: int, result: dict, options: dict | None = None) -> bool:
        """Insert one trial's result, with the trial options that ran it (kept in the
        result JSON as ``options``); False if it was already there."""
        if options is not None:
            result = {**result, "options": options}
        cur = self.db.execute(
            "INSERT OR IGNORE INTO trials VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
            (
                tid,
                result["robot"],
                result["scenario"],
                result["object"],
                result["method"],
                task_index,
                result["distance_m"],
                int(bool(result["success"])),
                result["grasp_time_s"],
                result["sim_time_s"],
                result["wall_s"],
                result["failure_reason"],
                json.dumps(result, sort_keys=True),
            ),
        )
        self.db.commit()
        return cur.rowcount == 1

    def forget_sweep_failures(self, tids: Iterable[str]) -> int:
        """Delete the rows of ``tids`` that ended as ``crashed`` or ``wall_limit`` (to run
        them again after a fix); returns how many."""
        tids = list(tids)
        cur = self.db.executemany(
            "DELETE FROM trials WHERE trial_id = ? AND failure_reason IN ('crashed', 'wall_limit')",
            [(t,) for t in tids],
        )
        self.db.commit()
        return cur.rowcount

    def results(self) -> list[dict]:
        return [json.loads(r[0]) for r in self.db.execute("SELECT result FROM trials")]

    def count(self) -> int:
        return self.db.execute("SELECT COUNT(*) FROM trials").fetchone()[0]

    def close(self) -> None:
        self.db.close()
