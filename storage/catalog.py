"""The catalog: episodes, DART iterations, jobs and checkpoints in SQLModel tables.

SQLite at `<data>/smil.db` by default; `SMIL_DATABASE_URL` selects another database. The
schema is kept by alembic migrations (`storage/migrations`), applied on open.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from alembic import command
from alembic.config import Config
from sqlalchemy import event
from sqlalchemy.exc import DatabaseError
from sqlmodel import Session, SQLModel, create_engine, select

from errors import SmilError
from storage.models import Checkpoint, DartIteration, Episode, Job, utcnow

MIGRATIONS = Path(__file__).parent / "migrations"


class NotFound(SmilError, KeyError):
    def __str__(self) -> str:
        return str(self.args[0])


def database_url(data_dir: Path) -> str:
    return os.environ.get("SMIL_DATABASE_URL") or f"sqlite:///{Path(data_dir) / 'smil.db'}"


class CatalogDamaged(SmilError, RuntimeError):
    """The catalog's database cannot be used as it is: damaged or not a database."""

    def __init__(self, url: str, problem: str):
        self.url, self.problem = url, problem
        super().__init__(f"the catalog {sqlite_path(url) or url} is damaged: {problem}")


def sqlite_path(url: str) -> Path | None:
    """The file of a SQLite URL (None for other databases and in-memory ones)."""
    prefix = "sqlite:///"
    return Path(url[len(prefix):]) if url.startswith(prefix) and url != prefix else None


class Catalog:
    def __init__(self, url: str):
        self.url = url
        path = sqlite_path(url)
        self.created = path is not None and not path.exists()  # a new, empty catalog
        self.engine = create_engine(url)
        if url.startswith("sqlite"):
            event.listen(self.engine, "connect", _sqlite_pragmas)
        try:
            if path is not None and not self.created:
                self._check_integrity()
            self._migrate()
        except DatabaseError as e:
            self.engine.dispose()
            raise CatalogDamaged(url, _first_line(e)) from None
        except CatalogDamaged:
            self.engine.dispose()
            raise

    def _check_integrity(self) -> None:
        """SQLite's quick check: damaged pages anywhere in the file are found now, at open,
        not by the first query that happens to read them."""
        with self.engine.connect() as conn:
            rows = [r[0] for r in conn.exec_driver_sql("PRAGMA quick_check(5)")]
        if rows != ["ok"]:
            problem = " ".join(" ".join(rows).split())  # one line, whatever SQLite said
            raise CatalogDamaged(self.url, problem[:300])

    def _migrate(self) -> None:
        cfg = Config()
        cfg.set_main_option("script_location", str(MIGRATIONS))
        cfg.set_main_option("sqlalchemy.url", self.url)
        with self.engine.begin() as conn:
            cfg.attributes["connection"] = conn
            command.upgrade(cfg, "head")

    @contextmanager
    def session(self) -> Iterator[Session]:
        with Session(self.engine, expire_on_commit=False) as s:
            yield s

    # -- episodes ----------------------------------------------------------------------
    def put_episode(self, ep: Episode) -> Episode:
        ep.updated_at = utcnow()
        with self.session() as s:
            merged = s.merge(ep)
            s.commit()
            s.refresh(merged)
            return merged

    def episode(self, episode_id: str) -> Episode:
        with self.session() as s:
            ep = s.get(Episode, episode_id)
            if ep is None:
                raise NotFound(f"no episode {episode_id!r}")
            return ep

    def episodes(self, task: str | None = None, mode: str | None = None,
                 dart_iteration: int | None = None, deleted: bool | None = False,
                 map_name: str | None = None) -> list[Episode]:
        """Episodes matching every given filter, oldest first. deleted=None: both."""
        q = select(Episode)
        if task is not None:
            q = q.where(Episode.task == task)
        if mode is not None:
            q = q.where(Episode.mode == mode)
        if dart_iteration is not None:
            q = q.where(Episode.dart_iteration == dart_iteration)
        if deleted is not None:
            q = q.where(Episode.deleted == deleted)
        if map_name is not None:
            q = q.where(Episode.map == map_name)
        with self.session() as s:
            return list(s.exec(q.order_by(Episode.start_time, Episode.id)))

    def replace_episodes(self, rows: list[Episode]) -> None:
        """All episode rows at once, in one transaction: if any row fails, the catalog
        keeps what it had."""
        with self.session() as s:
            for ep in s.exec(select(Episode)):
                s.delete(ep)
            s.flush()
            for row in rows:
                s.add(row)
            s.commit()

    # -- the other tables (filled in by the trainer and the server) ----------------------
    def put(self, row: SQLModel) -> SQLModel:
        with self.session() as s:
            merged = s.merge(row)
            s.commit()
            s.refresh(merged)
            return merged

    def dart_iterations(self) -> list[DartIteration]:
        with self.session() as s:
            return list(s.exec(select(DartIteration).order_by(DartIteration.iteration)))

    def jobs(self) -> list[Job]:
        with self.session() as s:
            return list(s.exec(select(Job).order_by(Job.created_at)))

    def job(self, job_id: str) -> Job:
        return self._get(Job, job_id, "job")

    def checkpoints(self) -> list[Checkpoint]:
        with self.session() as s:
            return list(s.exec(select(Checkpoint).order_by(Checkpoint.created_at)))

    def checkpoint(self, checkpoint_id: str) -> Checkpoint:
        return self._get(Checkpoint, checkpoint_id, "checkpoint")

    def _get(self, table: type[SQLModel], key: str, what: str):
        with self.session() as s:
            row = s.get(table, key)
            if row is None:
                raise NotFound(f"no {what} {key!r}")
            return row


def _first_line(e: Exception) -> str:
    orig = getattr(e, "orig", None)
    return str(orig or e).splitlines()[0]


def _sqlite_pragmas(dbapi_conn, _record) -> None:
    cur = dbapi_conn.cursor()
    cur.execute("PRAGMA journal_mode=WAL")  # readers (the page) never block the recorder
    cur.execute("PRAGMA synchronous=NORMAL")
    cur.close()
