"""Geometry: environment labels and clearance at known points."""

import pytest

from sim.env import as_world


@pytest.mark.parametrize("point,label", [((20, 1.5), "hallway"), ((17, 7), "classroom"),
                                         ((45, 9), "classroom"), ((1, 1), "hallway"),
                                         ((22, 6), None)])
def test_environment_label_on_floor3(point, label):
    assert as_world("floor3").environment_at(*point) == label


def test_environment_label_on_floor1_both_sides():
    w = as_world("floor1")
    assert w.environment_at(16, -4) == "classroom"  # south classroom
    assert w.environment_at(25, 7) == "classroom"  # north classroom
    assert w.environment_at(30, 1.7) == "hallway"


def test_clearance(straight_world):
    w = straight_world
    assert w.clearance_at(5, 1.5) == pytest.approx(1.5)
    assert w.clearance_at(12, 1.5) == pytest.approx(0.9 - 0.25)  # to the bin
    assert w.clearance_at(8, 6) == 0.0  # inside the desk
    assert w.collides([12.0], [0.6 + 0.25 + 0.1]).tolist() == [True]
