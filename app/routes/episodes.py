"""Episodes: list, show, edit (trim, relabel, environment mark, delete), frames, the
per-frame series for the review chart, the file; and what a training selection holds."""

from __future__ import annotations

import threading
from collections import OrderedDict

from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import FileResponse, Response
from pydantic import Field, ValidationError

from app.api_models import EpisodeOut, EpisodeSeries, FloorCount, SelectionSummary
from app.episode_ops import Delete, Operation, Relabel, Restore, Trim
from app.http_edge import FrameIndex, Name, Seed, StrictBody, error_detail
from app.jobs import TrainParams, selection_for_form
from app.routes.common import check_task
from sim.tasks import ENVIRONMENTS
from storage.datadir import DataDir
from storage.edits import Edits
from storage.reader import EpisodeFileError, EpisodeReader
from storage.schema import MAX_DART_ITERATION

OPEN_READERS = 8  # episodes kept open for frame requests (review scrubs one at a time)


MAX_OPS = 32  # operations in one request


class EpisodePatch(StrictBody):
    """`ops`: the edits (`app.episode_ops`), applied in order. `trim_start`, `trim_end`,
    `task` and `deleted` are shorthands for a trim (the end not given is kept), a relabel of
    the whole episode and a delete or restore, applied before `ops`."""

    trim_start: FrameIndex | None = None
    trim_end: FrameIndex | None = None
    task: Name | None = None
    deleted: bool | None = None
    ops: list[Operation] = Field(default_factory=list, max_length=MAX_OPS)

    def operations(self, ep) -> list:
        ops = []
        if self.trim_start is not None or self.trim_end is not None:
            ops.append(Trim(ep.trim_start if self.trim_start is None else self.trim_start,
                            ep.trim_end if self.trim_end is None else self.trim_end))
        if self.task is not None:
            check_task(self.task)
            ops.append(Relabel(self.task))
        if self.deleted is not None:
            ops.append(Delete() if self.deleted else Restore())
        return ops + list(self.ops)


class ReaderCache:
    """Open readers by episode, least recently used closed first. A reader seeks a shared
    file, so each has a lock; a changed file (new size) is reopened."""

    def __init__(self, data: DataDir, size: int = OPEN_READERS):
        self.data, self.size = data, size
        self._lock = threading.Lock()
        self._open: OrderedDict[str, tuple[int, EpisodeReader, threading.Lock]] = OrderedDict()

    def frame_jpeg(self, episode_id: str, index: int) -> bytes:
        reader, lock = self._reader(episode_id)
        with lock:
            return reader.frame(index).jpeg

    def series(self, episode_id: str) -> dict[str, list]:
        reader, lock = self._reader(episode_id)
        with lock:
            return reader.series()

    def positions(self, episode_id: str) -> list[tuple[float, float]]:
        reader, lock = self._reader(episode_id)
        with lock:
            return reader.positions()

    def _reader(self, episode_id: str) -> tuple[EpisodeReader, threading.Lock]:
        ep = self.data.catalog.episode(episode_id)
        with self._lock:
            hit = self._open.get(episode_id)
            if hit is not None and hit[0] == ep.file_size:
                self._open.move_to_end(episode_id)
                return hit[1], hit[2]
            reader = EpisodeReader(self.data.path_of(ep))
            if hit is not None:
                hit[1].close()
            self._open[episode_id] = (ep.file_size, reader, threading.Lock())
            while len(self._open) > self.size:
                _, (_, old, old_lock) = self._open.popitem(last=False)
                with old_lock:
                    old.close()
            return reader, self._open[episode_id][2]


def _int_list(text: str | None, what: str) -> tuple[int, ...] | None:
    if not text:
        return None
    try:
        values = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        values = (-1,)
    if len(text) > 1000 or any(not 0 <= v <= MAX_DART_ITERATION for v in values):
        raise HTTPException(422, f"{what}: expected numbers in [0, {MAX_DART_ITERATION}] "
                                 "separated by commas")
    return values


def floor_of(name: str, data: DataDir):
    """The map an episode was recorded on, if this server has it (built in, or a file in the
    data folder's maps/ of that name); else None."""
    from sim.mapfile import MapError, builtin_maps, load_map

    path = data.root / "maps" / f"{name}.json"
    if name not in builtin_maps() and not path.is_file():
        return None
    try:
        return load_map(name if name in builtin_maps() else path)
    except MapError:
        return None


def path_picture(spec, path: list[tuple[float, float]]) -> bytes:
    import io

    import numpy as np

    from sim.topdown import draw_path, draw_topdown

    if spec is None:
        img = draw_path(path)
    else:
        img = draw_topdown(spec, path=np.asarray(path) if len(path) > 1 else None, scale=12.0)
    out = io.BytesIO()
    img.save(out, format="PNG")
    return out.getvalue()


def router(data: DataDir, auth) -> APIRouter:
    r = APIRouter(dependencies=[auth])
    readers = ReaderCache(data)

    @r.get("/api/episodes", response_model=list[EpisodeOut])
    def episodes(task: str | None = Query(None, max_length=200),
                 mode: str | None = Query(None, max_length=200),
                 map: str | None = Query(None, max_length=200),  # noqa: A002 - the API's name
                 dart_iteration: int | None = Query(None, ge=0, le=MAX_DART_ITERATION),
                 interventions: bool | None = None,
                 deleted: bool = False,
                 include_deleted: bool = False):
        """deleted=true lists only deleted episodes; include_deleted=true lists all;
        interventions=true those where a person took over from the policy, false the others."""
        return [e.to_json() for e in data.catalog.episodes(
            task=task, mode=mode, dart_iteration=dart_iteration, map_name=map,
            deleted=None if include_deleted else deleted, interventions=interventions)]

    @r.get("/api/episodes/{episode_id}", response_model=EpisodeOut)
    def episode(episode_id: str):
        return data.catalog.episode(episode_id).to_json()

    @r.patch("/api/episodes/{episode_id}", response_model=EpisodeOut)
    def patch_episode(episode_id: str, body: EpisodePatch):
        """Every edit in the body is checked before any is saved: one that does not fit the
        episode is a 422 that changes nothing."""
        ep = data.catalog.episode(episode_id)
        ops = body.operations(ep)
        return (data.edit(episode_id, *ops) if ops else ep).to_json()

    @r.get("/api/episodes/{episode_id}/frames/{index}.jpg")
    def frame_jpeg(episode_id: str, index: FrameIndex):
        try:
            jpeg = readers.frame_jpeg(episode_id, index)
        except IndexError as e:
            raise HTTPException(404, str(e)) from None
        except EpisodeFileError as e:
            raise HTTPException(422, str(e)) from None
        return Response(jpeg, media_type="image/jpeg",
                        headers={"Cache-Control": "private, max-age=3600"})

    @r.get("/api/episodes/{episode_id}/series", response_model=EpisodeSeries)
    def series(episode_id: str):
        """Per recorded frame: time, label and executed commands, and the environment and
        task as training sees them (relabels and the environment mark applied)."""
        edits = Edits.of_row(data.catalog.episode(episode_id))
        try:
            s = edits.apply_to_series(readers.series(episode_id))
        except EpisodeFileError as e:
            raise HTTPException(422, str(e)) from None
        return s | {"t": [round(t, 4) for t in s["t"]],
                    "environment": [ENVIRONMENTS.index(e) if e in ENVIRONMENTS else 0
                                    for e in s["environment"]]}

    @r.get("/api/episodes/{episode_id}/map.png", response_class=Response,
           responses={200: {"content": {"image/png": {}}, "description": "a PNG picture"}})
    def episode_map(episode_id: str):
        """The floor seen from above with the episode's path (the simulator's floor; for a
        map this server does not have, or a real robot's odometry, the path alone)."""
        ep = data.catalog.episode(episode_id)
        try:
            path = readers.positions(episode_id)
        except EpisodeFileError as e:
            raise HTTPException(422, str(e)) from None
        png = path_picture(floor_of(ep.map, data), path)
        return Response(png, media_type="image/png", headers={"Cache-Control": "private, max-age=60"})

    @r.get("/api/episodes/{episode_id}/file")
    def episode_file(episode_id: str):
        ep = data.catalog.episode(episode_id)
        return FileResponse(data.path_of(ep), media_type="application/octet-stream",
                            filename=f"{ep.id}.mcap")

    @r.get("/api/training/selection", response_model=SelectionSummary)
    def training_selection(tasks: str | None = Query(None, max_length=1000),
                           dart_iterations: str | None = Query(None, max_length=1000),
                           maps: str | None = Query(None, max_length=2000),
                           variant: str = Query("smil", max_length=100),
                           preset: str = Query("cpu-quick", max_length=100),
                           corrections: bool = True,
                           correction_window: int = Query(0, ge=0, le=200),
                           seed: Seed | None = None):
        """What training with these parameters would use: episodes and frames (trims
        applied), per task in the training and validation split, and what is missing."""
        names = [t for t in (tasks or "").split(",") if t] or None
        for t in names or ():
            check_task(t)
        floors = [m for m in (maps or "").split(",") if m] or None
        iterations = _int_list(dart_iterations, "dart_iterations")
        try:
            params = TrainParams(tasks=names, dart_iterations=list(iterations) if iterations else None,
                                 maps=floors, variant=variant, preset=preset, seed=seed,
                                 corrections=corrections, correction_window=correction_window)
        except ValidationError as e:
            raise HTTPException(422, error_detail(e.errors())) from None
        return selection_for_form(params, data)

    @r.get("/api/training/floors", response_model=list[FloorCount])
    def training_floors():
        """The floors episodes were recorded on, with how many (not deleted) each."""
        counts: dict[str, int] = {}
        for ep in data.catalog.episodes():
            counts[ep.map] = counts.get(ep.map, 0) + 1
        return [{"name": name, "episodes": n} for name, n in sorted(counts.items())]

    return r
