"""The results table of a sweep: one SQLite file, ``DIR/sweep.sqlite``.

Why SQLite (the standard library's ``sqlite3``) and not Parquet: a sweep appends one row per case
as it finishes, from a process that may be killed at any moment (Ctrl-C, ``kill -9``, a lost
node).  SQLite commits each row in its own atomic transaction (rollback journal, ``synchronous
= FULL``): after a kill the file holds every case committed before it and no half row, with no
extra dependency.  Parquet files are written whole (a row group at a time) and are immutable, so
appending per case would mean one file per case or rewriting the table, and a kill during the
write leaves a broken footer.  The case's key is the table's primary key, so a case can never be
recorded twice: resuming solves only the keys that are absent.

Tables: ``study`` (one row: the sweep's identity -- car, event, options -- and its axes, JSON)
and ``cases`` (one row per finished case, solved or failed; a failed case has no time).
"""

from __future__ import annotations

import json
import sqlite3
from datetime import datetime
from pathlib import Path

from ocp.errors import InputError

FILE = "sweep.sqlite"

SCHEMA = """
CREATE TABLE IF NOT EXISTS study (
    id INTEGER PRIMARY KEY CHECK (id = 1),
    identity TEXT NOT NULL,        -- hash of the car, event and options (not the axes)
    definition TEXT NOT NULL       -- JSON: event, vehicle, options, axes of the latest run
);
CREATE TABLE IF NOT EXISTS cases (
    key TEXT PRIMARY KEY,          -- Case.key
    status TEXT NOT NULL CHECK (status IN ('solved', 'failed')),
    overrides TEXT NOT NULL,       -- JSON object, SI
    elapsed_time_s REAL,           -- the event's score; NULL when failed
    lap_times_s TEXT,              -- JSON object
    ipopt_status TEXT NOT NULL,    -- of the last attempt
    iterations INTEGER NOT NULL,   -- summed over attempts
    attempts TEXT NOT NULL,        -- JSON list: start, status, iterations, solve time
    warm_from TEXT,                -- key of the neighbour it started from, or NULL (cold)
    solve_time_s REAL NOT NULL,    -- IPOPT wall time, summed over attempts
    structure TEXT NOT NULL,       -- key of the built problem it was solved on
    worker TEXT NOT NULL,          -- host:pid
    finished TEXT NOT NULL         -- ISO time
);
"""

COLUMNS = ("key", "status", "overrides", "elapsed_time_s", "lap_times_s", "ipopt_status",
           "iterations", "attempts", "warm_from", "solve_time_s", "structure", "worker",
           "finished")
JSON_COLUMNS = ("overrides", "lap_times_s", "attempts")


class Store:
    """The table of one sweep directory (one writer: the process that runs the sweep)."""

    def __init__(self, out_dir: Path, create: bool = True):
        path = Path(out_dir) / FILE
        if not create and not path.is_file():
            raise InputError(f"'{out_dir}' holds no sweep table ({FILE}); give the --out "
                             "directory of a mintime sweep")
        self.db = sqlite3.connect(path, timeout=30.0, isolation_level=None)
        self.db.execute("PRAGMA synchronous = FULL")
        self.db.executescript(SCHEMA)

    def close(self) -> None:
        self.db.close()

    def study(self) -> tuple[str, dict] | None:
        """The stored identity and definition, or None for a new table."""
        row = self.db.execute("SELECT identity, definition FROM study").fetchone()
        return None if row is None else (row[0], json.loads(row[1]))

    def set_study(self, identity: str, definition: dict) -> None:
        with self.db:
            self.db.execute("INSERT OR REPLACE INTO study VALUES (1, ?, ?)",
                            (identity, json.dumps(definition)))

    def keys(self) -> set[str]:
        """Keys of the cases already recorded."""
        return {k for (k,) in self.db.execute("SELECT key FROM cases")}

    def add(self, row: dict) -> bool:
        """Record one finished case in its own transaction; False if its key is already there."""
        row = {**row, "finished": datetime.now().astimezone().isoformat(timespec="seconds")}
        values = [json.dumps(row[c]) if c in JSON_COLUMNS else row[c] for c in COLUMNS]
        self.db.execute("BEGIN IMMEDIATE")
        try:
            cur = self.db.execute(f"INSERT OR IGNORE INTO cases VALUES "
                                  f"({', '.join('?' * len(COLUMNS))})", values)
            self.db.execute("COMMIT")
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        return cur.rowcount == 1

    def rows(self) -> list[dict]:
        """Every recorded case (JSON columns decoded), in the order they finished."""
        cur = self.db.execute(f"SELECT {', '.join(COLUMNS)} FROM cases ORDER BY rowid")
        out = []
        for values in cur:
            row = dict(zip(COLUMNS, values))
            for c in JSON_COLUMNS:
                row[c] = json.loads(row[c]) if row[c] is not None else None
            out.append(row)
        return out
