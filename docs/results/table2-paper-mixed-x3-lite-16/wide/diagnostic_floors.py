"""The three floors of "Every material anew" (docs/results.md), written into DIR:
floor3-mirror (floor 3 mirrored across its hallway's centre line: its classrooms to the
south, on the robot's right), floor3-mirror-look1 (that, in floor 1's materials) and
floor1-look3 (floor 1 in floor 3's materials). From the repository root:
    .venv/bin/python docs/results/table2-paper-mixed-x3-lite-16/wide/diagnostic_floors.py DIR
"""

import copy
import json
import sys
from pathlib import Path

MAPS = Path("sim/maps")
SHARED = ["hall_wall", "room_wall", "office_door", "hall_floor", "room_floor", "ceiling", "desk",
          "chair", "bin"]  # the materials both floors name


def mirrored(d: dict, axis: float) -> dict:
    d = copy.deepcopy(d)
    m = lambda p: [p[0], round(2 * axis - p[1], 6)]  # noqa: E731
    for w in d["walls"]:
        w["from"], w["to"] = m(w["from"]), m(w["to"])
    for r in d["regions"]:
        r["polygon"] = [m(p) for p in reversed(r["polygon"])]
        if "door" in r:
            r["door"] = {"from": m(r["door"]["from"]), "to": m(r["door"]["to"])}
    for o in d["obstacles"]:
        o["center"] = m(o["center"])
        if "yaw" in o:
            o["yaw"] = -o["yaw"]
    d["starts"] = {t: [[x, round(2 * axis - y, 6), -yaw] for x, y, yaw in s] for t, s in d["starts"].items()}
    return d


def in_looks_of(d: dict, other: dict) -> dict:
    d = copy.deepcopy(d)
    for k in SHARED:
        d["materials"][k] = other["materials"][k]
    return d


out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
f1, f3 = (json.loads((MAPS / f"{n}.json").read_text()) for n in ("floor1", "floor3"))
mirror = mirrored(f3, axis=1.5)  # floor 3's hallway is 3 m wide
for name, d, says in (("floor3-mirror", mirror, "floor 3 mirrored: its classrooms to the south"),
                      ("floor3-mirror-look1", in_looks_of(mirror, f1),
                       "floor 3 mirrored, in floor 1's materials"),
                      ("floor1-look3", in_looks_of(f1, f3), "floor 1 in floor 3's materials")):
    d["name"], d["description"] = name, says
    (out / f"{name}.json").write_text(json.dumps(d, indent=1))
    print(out / f"{name}.json")
