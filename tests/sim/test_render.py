"""The camera view: size, determinism, layered obstacles, distance shading, floors differ."""

import numpy as np
import pytest

from errors import UsageError
from sim.env import as_world, start_pose
from sim.render import Renderer


@pytest.fixture(scope="module")
def room_renderer(straight_world):
    return Renderer(straight_world, 320, 240)


def test_default_and_requested_sizes(straight_world):
    assert Renderer(straight_world).render((5, 1.5, 0)).shape == (240, 320, 3)
    img = Renderer(straight_world, 96, 72).render((5, 1.5, 0))
    assert img.shape == (72, 96, 3) and img.dtype == np.uint8
    with pytest.raises(ValueError, match="at least 8x8"):
        Renderer(straight_world, 4, 4)


def test_rendering_is_deterministic(room_renderer):
    a = room_renderer.render((7.0, 5.0, 0.3))
    b = room_renderer.render((7.0, 5.0, 0.3))
    assert np.array_equal(a, b)


def test_a_desk_is_lower_than_the_wall_behind_it(room_renderer):
    # From (5, 6) looking east: the desk's front face is 2.5 m away (0.75 m high), the
    # east wall 5 m away. Camera 0.35 m up, focal 160 px, horizon at row 120.
    col = room_renderer.render((5.0, 6.0, 0.0))[:, 160].astype(int)
    desk_top = 120 - 160 * (0.75 - 0.35) / 2.5  # row 94.4
    wall_top = 120 - 160 * (2.6 - 0.35) / 5.0  # row 48
    desk_bottom = 120 + 160 * 0.35 / 2.5  # row 142.4
    wall_rows = col[int(wall_top) + 3: int(desk_top) - 2]
    desk_rows = col[int(desk_top) + 2: int(desk_bottom) - 2]
    # the white wall is grey (r = g = b), the brown desk is red over blue
    assert np.all(np.abs(wall_rows[:, 0] - wall_rows[:, 2]) < 4)
    assert np.all(desk_rows[:, 0] - desk_rows[:, 2] > 40)
    # the ceiling above the wall is not the wall
    above = col[: int(wall_top) - 2]
    assert not np.array_equal(above[-1], wall_rows[0])


def test_shading_darkens_with_distance(room_renderer):
    near = room_renderer.render((9.0, 8.0, 0.0))[120, 160].astype(int)  # east wall 1 m away
    far = room_renderer.render((4.5, 8.0, 0.0))[120, 160].astype(int)  # 5.5 m away
    assert near.sum() > far.sum() + 60


def test_walls_show_their_texture():
    img = Renderer(as_world("floor3"), 320, 240).render((1.0, 1.5, 0.4))
    wall = img[60:110, 250:300].reshape(-1, 3).astype(int)  # the south wall, on the right
    assert wall.std(axis=0).max() > 5  # bricks, not a flat colour


def test_views_differ_between_floors_and_poses():
    r3 = Renderer(as_world("floor3"), 160, 120)
    r1 = Renderer(as_world("floor1"), 160, 120)
    pose = start_pose(r3.world, "traverse_hallway", None)
    a, b = r3.render(pose), r1.render(pose)
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 10
    c = r3.render((pose[0] + 3.0, pose[1], pose[2] + 0.5))
    assert np.abs(a.astype(int) - c.astype(int)).mean() > 10


def test_many_robots_rendered_at_once_see_what_each_sees_alone(straight_world):
    """VecEnv draws its robots on numba's threads: the pixels must not depend on it, and
    only the robots asked for are drawn (a finished one keeps its last frame)."""
    from sim.render import Look

    for look in (Look(), Look(brightness=1.2, tint=(1.0, 0.95, 1.05))):
        r = Renderer(straight_world, 64, 48, look)
        poses = np.array([(3.0 + i, 1.5 + 0.1 * i, 0.3 * i) for i in range(6)])
        alone = np.stack([r.render(p) for p in poses])
        many = np.full_like(alone, 7)
        r.render_many(poses, many, np.array([0, 2, 3, 5]))
        assert np.array_equal(many[[0, 2, 3, 5]], alone[[0, 2, 3, 5]])
        assert (many[[1, 4]] == 7).all()


def test_a_binned_camera_reads_out_the_rounded_mean_of_each_2x2_block(straight_world):
    """binning=2 (what evaluation renders the policy's input with): each pixel is the
    rounded mean of a 2x2 block of the full camera's, graded first, drawn one by one, many
    at once, or in a VecEnv with a robot of its own look."""
    from sim.env import VecEnv
    from sim.render import Look

    def blocks(img):
        s = img.reshape(img.shape[0] // 2, 2, img.shape[1] // 2, 2, 3).astype(int).sum(axis=(1, 3))
        return ((s + 2) >> 2).astype(np.uint8)

    poses = np.array([(3.0 + i, 1.5 + 0.1 * i, 0.3 * i) for i in range(4)])
    for look in (Look(), Look(brightness=1.2, contrast=0.9, tint=(1.0, 0.95, 1.05))):
        full = Renderer(straight_world, 64, 48, look)
        binned = Renderer(straight_world, 64, 48, look, binning=2)
        assert binned.image_size == (32, 24)
        want = np.stack([blocks(full.render(p)) for p in poses])
        assert np.array_equal(np.stack([binned.render(p) for p in poses]), want)
        many = np.zeros_like(want)
        binned.render_many(poses, many, np.arange(len(poses)))
        assert np.array_equal(many, want)
    env = VecEnv(straight_world, 2, 64, 48, binning=2)
    env.set_look(look=Look(brightness=1.2, contrast=0.9, tint=(1.0, 0.95, 1.05)), robot=1)
    for i, pose in enumerate(poses[:2]):
        env.reset_one(i, None, pose=tuple(pose))
    obs = env.observe()
    assert obs.shape == (2, 24, 32, 3)
    own = want[1]  # the graded look's, the loop's last
    assert np.array_equal(obs[0], blocks(Renderer(straight_world, 64, 48).render(poses[0])))
    assert np.array_equal(obs[1], own)
    with pytest.raises(UsageError, match="binning"):
        Renderer(straight_world, 64, 48, binning=3)
