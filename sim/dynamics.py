"""Differential-drive motion with Create 2 limits and collisions, batched over robots."""

from __future__ import annotations

import math

import numpy as np

from sim.actions import MAX_ANGULAR_SPEED, MAX_LINEAR_SPEED
from sim.world import World


def wrap_angle(a):
    """An angle, or an array of them, into [-pi, pi): a float stays a float."""
    if isinstance(a, int | float):
        return (a + math.pi) % (2 * math.pi) - math.pi
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def step_poses(world: World, poses: np.ndarray, actions: np.ndarray, dt: float):
    """Advance (N, 3) poses by (N, 2) [steering, throttle] actions, already in [-1, 1].

    Returns the new poses and, per robot, whether its translation was blocked: a robot
    that would touch a wall or obstacle stays where it is (it may still turn in place,
    which a disk can always do). Steps are short enough (<= 2.5 cm at 20 Hz) not to tunnel.
    """
    x, y, yaw = poses[:, 0], poses[:, 1], poses[:, 2]
    w = actions[:, 0] * MAX_ANGULAR_SPEED
    v = actions[:, 1] * MAX_LINEAR_SPEED
    mid = yaw + 0.5 * w * dt  # midpoint heading: exact enough for arcs this short
    nx = x + v * dt * np.cos(mid)
    ny = y + v * dt * np.sin(mid)
    moving = v != 0.0
    blocked = np.zeros(len(poses), dtype=bool)
    if moving.any():
        blocked[moving] = world.collides(nx[moving], ny[moving])
    out = np.empty_like(poses)
    out[:, 0] = np.where(blocked, x, nx)
    out[:, 1] = np.where(blocked, y, ny)
    out[:, 2] = wrap_angle(yaw + w * dt)
    return out, blocked
