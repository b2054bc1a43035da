"""`smil serve`'s robot flags come from the backends' config dataclasses."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from typing import Literal

import pytest

from app.cli import build_parser
from app.robots import ROBOTS, Create2Config, Robot, RobotConfig, SimConfig, build_robot
from app.robots import flags as robot_flags


def _serve(argv: list[str]):
    return build_parser().parse_args(["serve", *argv])


def test_serve_flags_build_the_chosen_backends_config():
    assert robot_flags.robot_config(_serve([])) == SimConfig()
    args = _serve(["--robot", "create2", "--serial", "emulator", "--map", "floor1", "--width", "160"])
    assert robot_flags.robot_config(args) == Create2Config(serial="emulator", map="floor1", width=160)
    assert robot_flags.robot_config(_serve(["--appearance", "random"])) == SimConfig(appearance="random")
    assert robot_flags.robot_config(_serve(["--appearance", "wide"])) == SimConfig(appearance="wide")


def test_a_literal_field_refuses_other_values(capsys):
    with pytest.raises(SystemExit) as e:
        _serve(["--appearance", "sometimes"])
    assert e.value.code == 2 and "invalid choice: 'sometimes'" in capsys.readouterr().err


@dataclass(frozen=True)
class LidarConfig(RobotConfig):
    scan_hz: float = field(default=10.0, metadata={"help": "scans a second"})
    mode: Literal["near", "far"] = field(default="near", metadata={"help": "range"})


class LidarBot(Robot):  # a backend that exists only in this test
    kind = "lidarbot"
    config_class = LidarConfig


def test_a_new_backend_is_its_config_class_and_one_registry_entry(monkeypatch):
    monkeypatch.setitem(ROBOTS, "lidarbot", LidarBot)
    parser = argparse.ArgumentParser()
    robot_flags.add_robot_flags(parser)
    args = parser.parse_args(["--robot", "lidarbot", "--scan-hz", "25", "--mode", "far"])
    assert robot_flags.robot_config(args) == LidarConfig(scan_hz=25.0, mode="far")
    text = parser.format_help()
    assert "lidarbot: scans a second (default: 10.0)" in text
    assert "sim, create2, lidarbot" not in text  # --width is everyone's: no names before it


def test_capabilities_are_the_backends_own():
    sim = build_robot(SimConfig(width=64, height=48), dt=0.05)
    assert sim.can_reset and sim.world is not None and sim.world.spec.name == "floor3"
    assert sim.reset_to("to_hallway", seed=1) == sim.pose()
    assert not Create2Config.__dataclass_fields__.get("appearance")
    assert ROBOTS["create2"].world is None and not ROBOTS["create2"].can_reset
    with pytest.raises(TypeError, match="no robot backend takes a RobotConfig"):
        build_robot(RobotConfig(), dt=0.05)


def test_an_unknown_appearance_is_refused_by_each_way_in_with_the_names_it_takes():
    from app.experiment import Plan
    from app.robots.sim_robot import SimRobot
    from errors import SmilError

    with pytest.raises(SmilError, match=r"^appearance must be one of fixed, random, wide, any, got 'often'"):
        SimRobot(width=64, height=48, appearance="often")  # a config built by code, not flags
    with pytest.raises(SmilError, match=r"^--appearance must be one of fixed, random, wide, any"):
        Plan(appearance="often")  # or a plan.json edited by hand
