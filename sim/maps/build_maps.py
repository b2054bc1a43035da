"""Writes floor3.json (training floor) and floor1.json (test floor).

A development script, not imported by the package: the JSON files are the data, this only
keeps their walls, doors and furniture consistent. Run `python -m sim.maps.build_maps`
after editing and commit both outputs.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from sim.layout import hwall, r3, vwall

HERE = Path(__file__).parent


def _r(p):
    return [r3(v) for v in p]


def box(kind, x, y, sx, sy, h, material, yaw=0.0):
    return {"shape": "box", "kind": kind, "center": _r([x, y]), "size": _r([sx, sy]),
            "yaw": round(yaw, 3), "height": h, "material": material}


def cyl(kind, x, y, r, h, material):
    return {"shape": "cylinder", "kind": kind, "center": _r([x, y]), "radius": r, "height": h,
            "material": material}


def classroom(rid, x0, y0, x1, y1, door, hall_side_y, wall_mat, floor_mat):
    """A rectangular classroom whose door (a, b) is on its edge at y = hall_side_y."""
    region = {"id": rid, "kind": "classroom",
              "polygon": [_r([x0, y0]), _r([x1, y0]), _r([x1, y1]), _r([x0, y1])],
              "floor": floor_mat,
              "door": {"from": _r([door[0], hall_side_y]), "to": _r([door[1], hall_side_y])}}
    far_y = y1 if hall_side_y == y0 else y0
    walls = hwall(far_y, x0, x1, wall_mat) + vwall(x0, y0, y1, wall_mat) + vwall(x1, y0, y1, wall_mat)
    return region, walls


def desks_grid(xs, ys, size, chair_offset, desk_mat, chair_mat, chair_every=1):
    obs = []
    for j, y in enumerate(ys):
        for i, x in enumerate(xs):
            obs.append(box("desk", x, y, size[0], size[1], 0.75, desk_mat))
            if (i + j) % chair_every == 0:
                obs.append(box("chair", x, y + chair_offset, 0.45, 0.45, 0.85, chair_mat))
    return obs


def room_starts(room, door, hall_side_y):
    """(door start facing in, far-corner start facing the room centre) for one classroom."""
    x0, y0, x1, y1 = room
    inward = 1.0 if hall_side_y == y0 else -1.0
    dx = (door[0] + door[1]) / 2
    at_door = [round(dx, 3), round(hall_side_y + 0.55 * inward, 3), round(math.pi / 2 * inward, 3)]
    far_x = x1 - 0.6 if abs(dx - x0) < abs(dx - x1) else x0 + 0.6
    far_y = (y1 - 0.6) if inward > 0 else (y0 + 0.6)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    corner = [round(far_x, 3), round(far_y, 3), round(math.atan2(cy - far_y, cx - far_x), 3)]
    return at_door, corner


def floor3():
    L, W = 50.0, 3.0
    rooms = {  # id: (x0, x1, door)
        "C301": (13.0, 21.0, (14.2, 15.4)),
        "C302": (23.0, 31.0, (28.6, 29.8)),
        "C303": (33.0, 41.0, (34.2, 35.4)),
        "C304": (43.0, 50.0, (47.2, 48.4)),
    }
    regions = [{"id": "hall3", "kind": "hallway", "floor": "hall_floor",
                "polygon": [[0, 0], [L, 0], [L, W], [0, W]]}]
    walls = hwall(0, 0, L, "hall_wall") + vwall(0, 0, W, "hall_wall") + vwall(L, 0, W, "hall_wall")
    walls += hwall(W, 0, L, "hall_wall", gaps=[d for _, _, d in rooms.values()])
    # Closed office doors, 2 cm proud of the south wall: visual landmarks only.
    walls += [{"from": [x, 0.02], "to": [x + 0.9, 0.02], "material": "office_door"}
              for x in (4.0, 9.0, 17.0, 26.0, 37.0, 45.0)]
    obstacles = [
        box("pillar", 8.0, 0.2, 0.4, 0.4, 2.6, "concrete"),
        box("pillar", 22.0, 2.8, 0.4, 0.4, 2.6, "concrete"),
        box("pillar", 32.0, 0.2, 0.4, 0.4, 2.6, "concrete"),
        cyl("bin", 6.0, 2.65, 0.2, 0.6, "bin"),
        cyl("bin", 19.5, 0.35, 0.2, 0.6, "bin"),
        cyl("bin", 39.0, 2.6, 0.2, 0.6, "bin"),
        cyl("person", 11.5, 1.2, 0.22, 1.7, "person_blue"),
        cyl("person", 27.0, 1.9, 0.22, 1.65, "person_red"),
        box("bench", 42.0, 0.35, 1.5, 0.45, 0.45, "desk"),
    ]
    starts = {"traverse_hallway": [[1.0, 1.5, 0.0], [1.0, 1.0, 0.0], [1.0, 2.0, 0.1],
                                   [49.2, 1.5, 3.142], [49.2, 2.0, 3.142]],
              "traverse_classroom": [], "to_classroom": [[0.8, 1.5, 0.0], [0.8, 0.9, 0.0],
                                                         [0.8, 2.1, 0.0], [2.0, 1.5, 0.05],
                                                         [1.5, 1.2, -0.05]],
              "to_hallway": []}
    for rid, (x0, x1, door) in rooms.items():
        region, rw = classroom(rid, x0, W, x1, W + 8.0, door, W, "room_wall", "room_floor")
        regions.append(region)
        walls += rw
        cx = (x0 + x1) / 2
        obstacles += desks_grid([cx - 1.9, cx + 1.9], [5.4, 7.3, 9.2], (1.2, 0.6), 0.6,
                                "desk", "chair", chair_every=2)
        obstacles.append(cyl("bin", cx, W + 7.65, 0.2, 0.6, "bin"))
        at_door, corner = room_starts((x0, W, x1, W + 8.0), door, W)
        starts["traverse_classroom"].append(at_door)
        starts["to_hallway"].append(corner)
    starts["traverse_classroom"].append([14.8, 3.55, 1.2])
    starts["to_hallway"].append([13.6, 10.4, -0.8])
    return {
        "format": "smil-map/1", "name": "floor3",
        "description": "Training floor: one 50 m hallway, four classrooms to the north.",
        "wall_height": 2.6,
        "materials": {
            "hall_wall": {"color": [206, 196, 172], "pattern": "bricks"},
            "room_wall": {"color": [226, 224, 214], "pattern": "plain"},
            "office_door": {"color": [120, 82, 50], "pattern": "stripes"},
            "hall_floor": {"color": [150, 150, 146], "pattern": "checker"},
            "room_floor": {"color": [96, 110, 140], "pattern": "noise"},
            "ceiling": {"color": [236, 236, 232], "pattern": "plain"},
            "desk": {"color": [160, 110, 60], "pattern": "plain"},
            "chair": {"color": [60, 60, 70], "pattern": "plain"},
            "bin": {"color": [40, 120, 60], "pattern": "plain"},
            "concrete": {"color": [170, 170, 170], "pattern": "noise"},
            "person_blue": {"color": [40, 60, 150], "pattern": "plain"},
            "person_red": {"color": [170, 40, 40], "pattern": "plain"},
        },
        "ceiling": "ceiling",
        "walls": walls, "regions": regions, "obstacles": obstacles, "starts": starts,
    }


def floor1():
    L, W = 58.0, 3.4
    south = {"C101": (12.0, 20.0, (15.0, 16.2)), "C103": (31.0, 39.0, (36.0, 37.2))}
    north = {"C102": (21.0, 29.0, (22.0, 23.2)), "C104": (42.0, 50.0, (45.4, 46.6))}
    regions = [{"id": "hall1", "kind": "hallway", "floor": "hall_floor",
                "polygon": [[0, 0], [L, 0], [L, W], [0, W]]}]
    walls = vwall(0, 0, W, "hall_wall") + vwall(L, 0, W, "hall_wall")
    walls += hwall(0, 0, L, "hall_wall", gaps=[d for _, _, d in south.values()])
    walls += hwall(W, 0, L, "hall_wall", gaps=[d for _, _, d in north.values()])
    walls += [{"from": [x, W - 0.02], "to": [x + 1.0, W - 0.02], "material": "office_door"}
              for x in (5.0, 11.0, 33.0, 53.0)]
    obstacles = [  # more hallway clutter than floor 3, as in the paper
        box("pillar", 7.0, 0.25, 0.5, 0.5, 2.6, "pillar"),
        box("pillar", 25.0, 0.25, 0.5, 0.5, 2.6, "pillar"),
        box("pillar", 41.0, 3.15, 0.5, 0.5, 2.6, "pillar"),
        cyl("bin", 3.5, 3.0, 0.22, 0.7, "bin"),
        cyl("bin", 18.0, 3.0, 0.22, 0.7, "bin"),
        cyl("bin", 30.0, 0.4, 0.22, 0.7, "bin"),
        cyl("bin", 52.0, 0.4, 0.22, 0.7, "bin"),
        cyl("person", 9.5, 2.2, 0.23, 1.75, "person_green"),
        cyl("person", 33.5, 1.3, 0.23, 1.6, "person_yellow"),
        cyl("person", 48.0, 2.0, 0.23, 1.7, "person_green"),
        box("cabinet", 13.5, 3.1, 1.2, 0.5, 1.4, "cabinet"),
        box("cabinet", 55.0, 0.3, 0.9, 0.5, 1.4, "cabinet"),
    ]
    starts = {"traverse_hallway": [[1.0, 1.7, 0.0], [1.0, 1.2, 0.0], [1.0, 2.2, -0.1],
                                   [57.2, 1.7, 3.142], [57.2, 1.2, 3.142]],
              "traverse_classroom": [], "to_classroom": [[1.0, 1.7, 0.0], [1.0, 1.1, 0.0],
                                                         [1.0, 2.3, 0.0], [2.2, 1.7, -0.05],
                                                         [1.6, 2.0, 0.05]],
              "to_hallway": []}
    layout = [(rid, x0, x1, door, -8.0, 0.0, 0.0) for rid, (x0, x1, door) in south.items()]
    layout += [(rid, x0, x1, door, W, W + 8.0, W) for rid, (x0, x1, door) in north.items()]
    for rid, x0, x1, door, y0, y1, hall_y in sorted(layout):
        region, rw = classroom(rid, x0, y0, x1, y1, door, hall_y, "room_wall", "room_floor")
        regions.append(region)
        walls += rw
        inward = 1.0 if hall_y == y0 else -1.0
        rows = [hall_y + inward * d for d in (2.6, 4.5, 6.4)]
        obstacles += desks_grid([x0 + 2.0, x0 + 4.0, x0 + 6.0], rows, (1.0, 0.5),
                                0.5 * inward, "desk", "chair", chair_every=3)
        obstacles.append(box("pillar", x1 - 0.45, (y0 + y1) / 2, 0.5, 0.5, 2.6, "pillar"))
        at_door, corner = room_starts((x0, y0, x1, y1), door, hall_y)
        starts["traverse_classroom"].append(at_door)
        starts["to_hallway"].append(corner)
    starts["traverse_classroom"].append([15.6, -0.55, -1.2])
    starts["to_hallway"].append([21.6, 10.8, -0.9])
    return {
        "format": "smil-map/1", "name": "floor1",
        "description": "Test floor: a 58 m hallway, classrooms on both sides, more clutter.",
        "wall_height": 2.6,
        "materials": {
            "hall_wall": {"color": [170, 190, 205], "pattern": "stripes"},
            "room_wall": {"color": [232, 220, 170], "pattern": "noise"},
            "office_door": {"color": [70, 90, 120], "pattern": "plain"},
            "hall_floor": {"color": [176, 160, 140], "pattern": "noise"},
            "room_floor": {"color": [150, 120, 90], "pattern": "checker"},
            "ceiling": {"color": [220, 226, 230], "pattern": "plain"},
            "desk": {"color": [200, 200, 190], "pattern": "plain"},
            "chair": {"color": [30, 80, 140], "pattern": "plain"},
            "bin": {"color": [90, 90, 96], "pattern": "plain"},
            "pillar": {"color": [190, 150, 130], "pattern": "bricks"},
            "cabinet": {"color": [110, 110, 120], "pattern": "stripes"},
            "person_green": {"color": [40, 130, 70], "pattern": "plain"},
            "person_yellow": {"color": [210, 180, 40], "pattern": "plain"},
        },
        "ceiling": "ceiling",
        "walls": walls, "regions": regions, "obstacles": obstacles, "starts": starts,
    }


def main() -> None:
    for build in (floor3, floor1):
        data = build()
        path = HERE / f"{data['name']}.json"
        path.write_text(json.dumps(data, indent=1) + "\n")
        print(f"wrote {path}: {len(data['walls'])} walls, {len(data['obstacles'])} obstacles")


if __name__ == "__main__":
    main()
