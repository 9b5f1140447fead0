"""SQLite store of trial results: one row per trial, committed as each trial ends.

A trial's ``trial_id`` is derived from what defines it (the task line, the method and the
trial options), so a rerun of the same sweep finds the finished trials and skips them.
Rows are only ever inserted whole (one transaction per trial, ``INSERT OR IGNORE``), so an
interrupted sweep loses at most the trials in flight and never writes a row twice.

A database is checked before anything is written to it: its tables must be this store's
(:data:`TABLES`; an empty file or an SQLite database without tables is a new store) and
``PRAGMA quick_check`` must pass, so a foreign or damaged database is refused unchanged.
:meth:`ResultStore.open_readonly` (reports) opens with SQLite's ``mode=ro`` and never
writes, not even the tables.

Sweeps on one database share it through ``claims``: a sweep claims a trial (its process
id and host) before running it and the claim goes with the row's insert, so two sweeps
never run the same trial; a claim whose process is gone (same host, no such pid) is
taken over.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import sqlite3
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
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
#: The claims of running trials: trial id, the claiming process's id and host, and when
#: (s since the epoch).
CLAIM_COLUMNS = (
    "trial_id TEXT PRIMARY KEY",
    "pid INTEGER",
    "host TEXT",
    "claimed_at REAL",
)
#: The store's tables and their columns.
TABLES = {"trials": COLUMNS, "claims": CLAIM_COLUMNS}
#: The keys every stored result has: the columns taken from it.
RESULT_KEYS = tuple(
    c.split()[0] for c in COLUMNS if c.split()[0] not in ("trial_id", "task_index", "result")
)
_FIX = "give a dyngrasp results database, or a new file"
#: The first bytes of a compressed file, and the command that unpacks it next to itself
#: (the committed databases are gzip- or xz-compressed).
COMPRESSED = {b"\x1f\x8b": ("gzipped", "gunzip -k"), b"\xfd7zXZ\x00": ("xz-compressed", "xz -dk")}


def trial_id(task: dict, method: str, options: dict) -> str:
    """A stable id of one trial from its task line, method and options."""
    key = json.dumps({"task": task, "method": method, "options": options}, sort_keys=True)
    return hashlib.sha1(key.encode()).hexdigest()[:20]


def _names(columns: Iterable[str]) -> list[str]:
    return [c.split()[0] for c in columns]


def _pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class ResultStore:
    """Results of a sweep in the SQLite file ``path``, opened to append (created on first
    use); :meth:`open_readonly` opens one to read. Every SQLite failure is a
    DyngraspError naming the file."""

    def __init__(self, path: str | Path, *, _readonly: bool = False) -> None:
        self.path = Path(path)
        self.readonly = _readonly
        self.pid, self.host = os.getpid(), socket.gethostname()
        if _readonly:
            self.db = self._connect_readonly()
        else:
            if not self.path.parent.is_dir():
                raise DyngraspError(
                    f"cannot create {path}: directory {self.path.parent} does not exist"
                )
            if self.path.is_dir():
                raise DyngraspError(f"cannot open {path}: it is a directory ({_FIX})")
            try:
                self.db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            except sqlite3.Error as e:
                raise DyngraspError(f"cannot open {path}: {e} ({_FIX})") from None
        try:
            tables = self._check()
            if not _readonly:
                self.db.execute("PRAGMA journal_mode=WAL")
                for name, cols in TABLES.items():
                    if name not in tables:
                        self.db.execute(f"CREATE TABLE IF NOT EXISTS {name} ({', '.join(cols)})")
        except sqlite3.Error as e:
            self.db.close()
            raise DyngraspError(self._describe(e)) from None
        except DyngraspError:
            self.db.close()
            raise

    @classmethod
    def open_readonly(cls, path: str | Path) -> ResultStore:
        """The store ``path`` opened read-only (SQLite ``mode=ro``; a database on a
        read-only file system too): DyngraspError if it is missing, not this store's,
        damaged or has no rows."""
        store = cls(path, _readonly=True)
        if store.count() == 0:
            store.close()
            raise DyngraspError(
                f"{path} has no trial rows: run `dyngrasp bench ... --db {path}` first"
            )
        return store

    def _connect_readonly(self) -> sqlite3.Connection:
        """A read-only connection: ``mode=ro``, or, where SQLite cannot create the WAL
        index beside the file (a read-only directory), ``immutable=1`` as well."""
        if not self.path.exists():
            raise DyngraspError(
                f"no results database {self.path}: run `dyngrasp bench ... --db {self.path}` first"
            )
        if not self.path.is_file():
            raise DyngraspError(f"{self.path} is not a file: give a dyngrasp results database")
        uri = self.path.resolve().as_uri()
        try:
            db = sqlite3.connect(f"{uri}?mode=ro", uri=True, timeout=30.0)
            db.execute("SELECT 1 FROM sqlite_master LIMIT 1").fetchall()
            return db
        except sqlite3.OperationalError:
            if os.access(self.path.parent, os.W_OK):
                raise DyngraspError(
                    f"cannot read {self.path}: SQLite cannot open it read-only ({_FIX})"
                ) from None
        except sqlite3.DatabaseError as e:
            raise DyngraspError(self._not_a_database(e)) from None
        try:
            return sqlite3.connect(f"{uri}?mode=ro&immutable=1", uri=True)
        except sqlite3.Error as e:
            raise DyngraspError(f"cannot read {self.path}: {e} ({_FIX})") from None

    def _not_a_database(self, error: Exception) -> str:
        """Why ``self.path`` is refused: compressed (the committed databases are), or not
        SQLite at all."""
        with open(self.path, "rb") as fh:
            head = fh.read(8)
        for magic, (kind, unpack) in COMPRESSED.items():
            if head.startswith(magic):
                return (
                    f"{self.path} is {kind}: `{unpack} {self.path}` first, then give the "
                    "database it writes"
                )
        return f"{self.path} is not a dyngrasp results database: {error}"

    def _check(self) -> set[str]:
        """The tables present, after refusing (DyngraspError, nothing written) a file that
        is not SQLite, fails ``PRAGMA quick_check``, has tables not this store's or whose
        columns differ, or (read-only) has no ``trials``."""
        try:
            rows = self.db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
            tables = {r[0] for r in rows}
        except sqlite3.DatabaseError as e:
            raise DyngraspError(self._not_a_database(e)) from None
        try:
            check = [r[0] for r in self.db.execute("PRAGMA quick_check")]
        except sqlite3.DatabaseError as e:
            check = [str(e)]
        if check != ["ok"]:
            first = " ".join(" ".join(check[:2]).split())[:200]
            raise DyngraspError(
                f"{self.path} is damaged (SQLite quick_check: {first}): restore it from a "
                "copy, or sweep into a new file"
            )
        foreign = sorted(tables - set(TABLES))
        if foreign:
            raise DyngraspError(
                f"{self.path} is not a dyngrasp results database (it has table(s) "
                f"{', '.join(foreign)}): {_FIX}"
            )
        for name in tables:
            have = [r[1] for r in self.db.execute(f"PRAGMA table_info({name})")]
            if have != _names(TABLES[name]):
                raise DyngraspError(
                    f"{self.path} is not a dyngrasp results database (its {name} table has "
                    f"columns {', '.join(have)}): {_FIX}"
                )
        if self.readonly and "trials" not in tables:
            raise DyngraspError(
                f"{self.path} is not a dyngrasp results database (no trials table): {_FIX}"
            )
        return tables

    def _describe(self, e: sqlite3.Error) -> str:
        """One line for an SQLite failure on this store."""
        if "full" in str(e).lower():
            return (
                f"cannot write {self.path}: the disk is full; every finished row is kept "
                "(free space and rerun the same command to resume)"
            )
        return f"{self.path}: SQLite error: {e} ({_FIX})"

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        """One immediate transaction (committed, or rolled back on failure); SQLite's
        failures become DyngraspError."""
        if self.readonly:
            raise DyngraspError(f"{self.path} is open read-only")
        try:
            self.db.execute("BEGIN IMMEDIATE")
            try:
                yield self.db
                self.db.execute("COMMIT")
            except BaseException:
                self._rollback()
                raise
        except sqlite3.Error as e:
            raise DyngraspError(self._describe(e)) from None

    def _rollback(self) -> None:
        """Roll back the open transaction, if SQLite has not already (it does on a full
        disk)."""
        if self.db.in_transaction:
            try:
                self.db.execute("ROLLBACK")
            except sqlite3.Error:
                pass

    def finished_ids(self) -> set[str]:
        return {row[0] for row in self.db.execute("SELECT trial_id FROM trials")}

    def claim(self, tid: str) -> bool:
        """Claim trial ``tid`` for this process: True if it is not finished and not held
        by another live process (a claim of a process that no longer exists on this host
        is taken over); False if another sweep has it or it is done."""
        with self._write() as db:
            if db.execute("SELECT 1 FROM trials WHERE trial_id = ?", (tid,)).fetchone():
                return False
            row = db.execute("SELECT pid, host FROM claims WHERE trial_id = ?", (tid,)).fetchone()
            if row is not None:
                pid, host = row
                mine = (pid, host) == (self.pid, self.host)
                if not mine and (host != self.host or _pid_alive(pid)):
                    return False
            db.execute(
                "INSERT OR REPLACE INTO claims VALUES (?, ?, ?, strftime('%s', 'now'))",
                (tid, self.pid, self.host),
            )
        return True

    def release(self, tid: str) -> None:
        """Drop this process's claim on ``tid`` (a trial it will not finish)."""
        with self._write() as db:
            db.execute(
                "DELETE FROM claims WHERE trial_id = ? AND pid = ? AND host = ?",
                (tid, self.pid, self.host),
            )

    def add(self, tid: str, task_index: int, result: dict, options: dict | None = None) -> bool:
        """Insert one trial's result, with the trial options that ran it (kept in the
        result JSON as ``options``), and drop its claim; False if it was already there."""
        if options is not None:
            result = {**result, "options": options}
        row = (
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
        )
        marks = ",".join("?" * len(row))
        with self._write() as db:
            cur = db.execute(f"INSERT OR IGNORE INTO trials VALUES ({marks})", row)
            db.execute("DELETE FROM claims WHERE trial_id = ?", (tid,))
        return cur.rowcount == 1

    def forget_sweep_failures(self, tids: Iterable[str]) -> int:
        """Delete the rows of ``tids`` that ended as ``crashed`` or ``wall_limit`` (to run
        them again after a fix); returns how many."""
        tids = list(tids)
        with self._write() as db:
            cur = db.executemany(
                "DELETE FROM trials WHERE trial_id = ? "
                "AND failure_reason IN ('crashed', 'wall_limit')",
                [(t,) for t in tids],
            )
        return cur.rowcount

    def results(self) -> list[dict]:
        """Every stored result; DyngraspError naming the first row whose ``result`` is
        not a JSON object with :data:`RESULT_KEYS`."""
        out = []
        for tid, text in self.db.execute("SELECT trial_id, result FROM trials"):
            try:
                r = json.loads(text)
            except (TypeError, ValueError, RecursionError) as e:
                raise DyngraspError(
                    f"{self.path}: row {tid}: its result is not JSON ({type(e).__name__}): "
                    "delete the row or sweep into a new file"
                ) from None
            missing = [k for k in RESULT_KEYS if k not in r] if isinstance(r, dict) else None
            if missing is None or missing:
                lacks = "is not an object" if missing is None else f"lacks {', '.join(missing)}"
                raise DyngraspError(
                    f"{self.path}: row {tid}: its result {lacks}: delete the row or sweep "
                    "into a new file"
                )
            out.append(r)
        return out

    def count(self) -> int:
        return self.db.execute("SELECT COUNT(*) FROM trials").fetchone()[0]

    def versions(self) -> set[str]:
        """The dyngrasp versions that ran the stored rows (a row without one counts as
        ``"unknown"``)."""
        out = set()
        for (text,) in self.db.execute("SELECT result FROM trials"):
            try:
                r = json.loads(text)
            except (TypeError, ValueError, RecursionError):
                r = None
            out.add(str(r.get("version", "unknown")) if isinstance(r, dict) else "unknown")
        return out

    def close(self) -> None:
        """Drop this process's remaining claims (trials it did not finish) and close. A
        claim that cannot be dropped (a full disk) is left: once this process is gone it
        is stale, and the next sweep takes it over."""
        try:
            if not self.readonly:
                with self._write() as db:
                    db.execute(
                        "DELETE FROM claims WHERE pid = ? AND host = ?", (self.pid, self.host)
                    )
        except DyngraspError:
            pass
        finally:
            self.db.close()
