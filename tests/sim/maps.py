"""Small constructed maps for tests: a straight hallway with three classrooms, an L."""

from __future__ import annotations

import copy
import math

MATERIALS = {
    "wall": {"color": [220, 220, 220], "pattern": "plain"},
    "hall_floor": {"color": [150, 150, 150], "pattern": "checker"},
    "room_floor": {"color": [90, 100, 140], "pattern": "noise"},
    "desk": {"color": [160, 110, 60], "pattern": "plain"},
    "bin": {"color": [40, 120, 60], "pattern": "plain"},
}


def _walls(points, material="wall"):
    return [{"from": list(a), "to": list(b), "material": material} for a, b in zip(points, points[1:])]


def straight() -> dict:
    """Hallway x 0-30, y 0-3; classrooms A, B, C north of it with doors at x 6, 16, 26."""
    rooms = {"A": (4, 10, 6.0), "B": (14, 20, 16.0), "C": (24, 30, 26.0)}
    walls = _walls([(0, 3), (0, 0), (30, 0), (30, 3)])
    cuts = [0.0]
    for _, (_, _, d) in rooms.items():
        cuts += [d, d + 1.2]
    cuts.append(30.0)
    for a, b in zip(cuts[::2], cuts[1::2]):
        walls += _walls([(a, 3), (b, 3)])
    regions = [{"id": "hall", "kind": "hallway", "floor": "hall_floor",
                "polygon": [[0, 0], [30, 0], [30, 3], [0, 3]]}]
    for rid, (x0, x1, d) in rooms.items():
        walls += _walls([(x0, 3), (x0, 9), (x1, 9), (x1, 3)])
        regions.append({"id": rid, "kind": "classroom", "floor": "room_floor",
                        "polygon": [[x0, 3], [x1, 3], [x1, 9], [x0, 9]],
                        "door": {"from": [d, 3], "to": [d + 1.2, 3]}})
    return {
        "format": "smil-map/1", "name": "straight", "wall_height": 2.6,
        "materials": copy.deepcopy(MATERIALS), "walls": walls, "regions": regions,
        "obstacles": [
            {"shape": "box", "center": [8, 6], "size": [1.0, 0.5], "yaw": 0.0, "height": 0.75,
             "material": "desk"},
            {"shape": "cylinder", "center": [12, 0.6], "radius": 0.25, "height": 0.9,
             "material": "bin"},
        ],
        "starts": {"traverse_hallway": [[1, 1.5, 0]], "traverse_classroom": [[6.6, 3.6, math.pi / 2]],
                   "to_classroom": [[1, 1.5, 0]], "to_hallway": [[9.4, 8.4, -2.4]]},
    }


def l_shaped() -> dict:
    """An L hallway (east arm turning north) with a classroom on each arm."""
    walls = _walls([(0, 3), (0, 0), (20, 0), (20, 12), (17, 12), (17, 8.2)])
    walls += _walls([(17, 7), (17, 3), (7.2, 3)]) + _walls([(6, 3), (0, 3)])
    walls += _walls([(4, 3), (4, 9), (10, 9), (10, 3)])
    walls += _walls([(17, 5), (11, 5), (11, 11), (17, 11)])
    return {
        "format": "smil-map/1", "name": "l_shaped", "wall_height": 2.5,
        "materials": copy.deepcopy(MATERIALS), "walls": walls,
        "regions": [
            {"id": "hall", "kind": "hallway", "floor": "hall_floor",
             "polygon": [[0, 0], [20, 0], [20, 12], [17, 12], [17, 3], [0, 3]]},
            {"id": "R1", "kind": "classroom", "floor": "room_floor",
             "polygon": [[4, 3], [10, 3], [10, 9], [4, 9]], "door": {"from": [6, 3], "to": [7.2, 3]}},
            {"id": "R2", "kind": "classroom", "floor": "room_floor",
             "polygon": [[11, 5], [17, 5], [17, 11], [11, 11]],
             "door": {"from": [17, 7], "to": [17, 8.2]}},
        ],
        "obstacles": [
            {"shape": "cylinder", "center": [10, 1.2], "radius": 0.25, "height": 0.9, "material": "bin"},
            {"shape": "box", "center": [7, 6.5], "size": [1.2, 0.6], "height": 0.75, "material": "desk"},
            {"shape": "box", "center": [14, 8], "size": [1.0, 1.0], "yaw": 0.3, "height": 1.0,
             "material": "desk"},
        ],
        "starts": {"traverse_hallway": [[1, 1.5, 0]], "traverse_classroom": [[6.6, 3.6, math.pi / 2]],
                   "to_classroom": [[18.5, 11, -math.pi / 2]], "to_hallway": [[11.6, 5.6, 0.5]]},
    }
