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
from sqlalchemy import event, inspect
from sqlalchemy.exc import DatabaseError, IntegrityError
from sqlmodel import Session, SQLModel, create_engine, select, update

from errors import SmilError
from storage.models import Checkpoint, DaggerIteration, DartIteration, Episode, Job, utcnow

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
        self.engine = create_engine(url, pool_pre_ping=not url.startswith("sqlite"))
        if url.startswith("sqlite"):
            event.listen(self.engine, "connect", _sqlite_pragmas)
        try:
            if path is not None and path.exists():
                self._check_integrity()
            # a new, empty catalog (a new file, a new database): nothing was ever migrated
            self.created = not inspect(self.engine).has_table("alembic_version")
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
        try:
            return self.put(ep)  # a SELECT, then an INSERT or an UPDATE
        except IntegrityError:
            # another process inserted this id between the two (its recorder, or its adoption
            # of the same finished file): the row exists now, so the second try updates it
            return self.put(ep)

    def episode(self, episode_id: str) -> Episode:
        with self.session() as s:
            ep = s.get(Episode, episode_id)
            if ep is None:
                raise NotFound(f"no episode {episode_id!r}")
            return ep

    def episodes(self, task: str | None = None, mode: str | None = None,
                 dart_iteration: int | None = None, deleted: bool | None = False,
                 map_name: str | None = None, interventions: bool | None = None) -> list[Episode]:
        """Episodes matching every given filter, oldest first. deleted=None: both;
        interventions True: those where a person took over at least once, False: none."""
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
        if interventions is not None:
            q = q.where(Episode.interventions > 0 if interventions else Episode.interventions == 0)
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

    # -- any row (put_episode's merge too); the other tables, filled in by the trainer and the server
    def put(self, row: SQLModel) -> SQLModel:
        with self.session() as s:
            merged = s.merge(row)
            s.commit()
            s.refresh(merged)
            return merged

    def dart_iterations(self) -> list[DartIteration]:
        with self.session() as s:
            return list(s.exec(select(DartIteration).order_by(DartIteration.iteration)))

    def dagger_iterations(self) -> list[DaggerIteration]:
        with self.session() as s:
            return list(s.exec(select(DaggerIteration).order_by(DaggerIteration.iteration)))

    def jobs(self, status: str | None = None, runs_on: str | None = None) -> list[Job]:
        q = select(Job)
        if status is not None:
            q = q.where(Job.status == status)
        if runs_on is not None:
            q = q.where(Job.runs_on == runs_on)
        with self.session() as s:
            return list(s.exec(q.order_by(Job.created_at)))

    def job(self, job_id: str) -> Job:
        return self._get(Job, job_id, "job")

    def claim_job(self, worker: str, kinds: tuple[str, ...], runs_on: str = "worker") -> Job | None:
        """The oldest queued job of these kinds, now running on `worker`; None when there
        is none. One conditional UPDATE per try: of two workers asking at once, exactly one
        gets each job, on PostgreSQL as on SQLite (no lock is held between read and write)."""
        while True:
            with self.session() as s:
                job_id = s.exec(select(Job.id).where(Job.status == "queued", Job.runs_on == runs_on,
                                                     Job.kind.in_(kinds))
                                .order_by(Job.created_at, Job.id).limit(1)).first()
                if job_id is None:
                    return None
                now = utcnow()
                won = s.execute(update(Job).where(Job.id == job_id, Job.status == "queued")
                             .values(status="running", worker=worker, started_at=now,
                                     heartbeat_at=now)).rowcount
                s.commit()
            if won:
                return self.job(job_id)
            # another worker took it between the read and the update: try the next one

    def update_job_if(self, job_id: str, expected: str, **values) -> bool:
        """Set a job's fields only if its status is still `expected` (a compare-and-set: a worker's
        late report cannot overwrite what the server decided meanwhile, or the reverse)."""
        with self.session() as s:
            n = s.execute(update(Job).where(Job.id == job_id, Job.status == expected)
                       .values(**values)).rowcount
            s.commit()
            return n == 1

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
