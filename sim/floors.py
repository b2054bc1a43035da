"""Floor SPECs: a comma-separated list of map names, map files and `generated:A-B`
(generated floors with seeds A to B; `generated:A` is one). Used by `smil collect
--floors`, `smil train --floors` and the experiment.

A generated floor is made (and checked with the expert) once, then kept as
`<cache>/gen-<seed>.json`, so the next use loads it; in a data folder that cache is its
`maps/` folder, where the page's evaluate button finds it by name too.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from errors import SmilError
from sim.mapfile import MapError, MapSpec, load_map, parse_map

GENERATED = re.compile(r"^generated:(\d+)(?:-(\d+))?$")
MAX_FLOORS = 1000


@dataclass(frozen=True)
class Floor:
    """One entry of a SPEC: a map NAME or PATH, or a generated floor's seed."""

    source: str | None = None
    seed: int | None = None

    @property
    def name(self) -> str:
        """The name episodes recorded on it carry (a file's own `name`)."""
        if self.seed is not None:
            return f"gen-{self.seed}"
        return load_map(self.source).name

    @property
    def label(self) -> str:
        """How tables name it: `generated:SEED`, or the map's name."""
        return f"generated:{self.seed}" if self.seed is not None else self.name

    def load(self, cache: Path | None = None) -> MapSpec:
        if self.seed is None:
            return load_map(self.source)
        path = cache / f"gen-{self.seed}.json" if cache is not None else None
        if path is not None and path.is_file():
            return load_map(path)
        from sim.generate import generate

        doc, _ = generate(self.seed)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".json.tmp")
            tmp.write_text(json.dumps(doc, indent=1) + "\n")
            tmp.replace(path)
        return parse_map(doc, source=doc["name"])


def load_floors(floors: list[Floor], cache: Path | None, workers: int | None = None,
                on_loaded: Callable[[Floor], None] | None = None) -> list[MapSpec]:
    """Every floor of a SPEC, in order. Floors not yet generated are made in `workers`
    processes at once (each takes seconds: the expert drives it 80 times), then cached."""
    todo = [f for f in floors if f.seed is not None and cache is not None
            and not (cache / f"gen-{f.seed}.json").is_file()]
    workers = min(workers or os.cpu_count() or 1, len(todo))
    made: set[Floor] = set()
    if workers > 1:  # without a cache the processes' floors would be lost
        with ProcessPoolExecutor(workers) as pool:
            for f, _ in zip(todo, pool.map(_make, todo, [cache] * len(todo))):
                made.add(f)
                if on_loaded:
                    on_loaded(f)
    out = []
    for f in floors:
        out.append(f.load(cache=cache))
        if on_loaded and f not in made:
            on_loaded(f)
    return out


def _make(floor: Floor, cache: Path | None) -> None:
    floor.load(cache=cache)


class FloorSpecError(SmilError, ValueError):
    """A floor SPEC that names no floor, or a generated:A-B that cannot be."""


def parse_floor_spec(text: str) -> list[Floor]:
    """The floors of a SPEC, in order; FloorSpecError naming the bad entry."""
    floors: list[Floor] = []
    for entry in (e.strip() for e in text.split(",")):
        if not entry:
            continue
        m = GENERATED.match(entry)
        if m:
            a, b = int(m.group(1)), int(m.group(2) or m.group(1))
            if b < a or b - a + 1 > MAX_FLOORS:
                raise FloorSpecError(f"floor spec {entry!r}: expected generated:A-B with A <= B and "
                                 f"at most {MAX_FLOORS} floors")
            floors += [Floor(seed=s) for s in range(a, b + 1)]
        elif entry.startswith("generated"):
            raise FloorSpecError(f"floor spec {entry!r}: expected generated:A-B (seeds A to B)")
        else:
            floors.append(Floor(source=entry))
    if not floors:
        raise FloorSpecError(f"floor spec {text!r} names no floor")
    return floors


def floor_names(text: str) -> tuple[str, ...]:
    """The names episodes on the SPEC's floors carry (no floor is generated for this)."""
    try:
        return tuple(f.name for f in parse_floor_spec(text))
    except MapError as e:
        raise FloorSpecError(str(e)) from None
