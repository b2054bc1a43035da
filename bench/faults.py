"""Fault injectors shared by the reliability bench and the tests: they damage real files
the way a failing disk or a stray command does."""

from __future__ import annotations

import os
import sqlite3
from pathlib import Path

DAMAGE = ("header", "truncated", "middle")


def damage_catalog(path: Path, how: str) -> None:
    """`header`: the file's first bytes overwritten; `truncated`: cut to a third;
    `middle`: the episode table's own page overwritten (past its page header)."""
    if how not in DAMAGE:
        raise ValueError(f"unknown damage {how!r}; expected one of {', '.join(DAMAGE)}")
    if how == "middle":
        page = _page_of(path, "episode")
    size = path.stat().st_size
    with open(path, "r+b") as f:
        if how == "header":
            f.write(b"\xde\xad" * 50)
        elif how == "truncated":
            f.truncate(size // 3)
        else:
            f.seek(page + 8)
            f.write(os.urandom(4000))


def _page_of(path: Path, table: str) -> int:
    """Byte offset of the table's root page."""
    with sqlite3.connect(path) as c:
        size = c.execute("PRAGMA page_size").fetchone()[0]
        root = c.execute("select rootpage from sqlite_master where name = ?", (table,)).fetchone()[0]
    return (root - 1) * size
