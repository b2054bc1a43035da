"""DART noise at collection: executed = clip(label + n), labels clean, Σ on /dart/noise."""

import time

import numpy as np
import pytest

from app.dart_noise import DartNoiser, DartSettings
from sim.actions import Action
from storage.datadir import DataDir


def test_executed_commands_have_the_requested_covariance_and_labels_stay():
    sigma = ((0.04, 0.01), (0.01, 0.02))
    noiser = DartNoiser()
    noiser.configure(DartSettings(enabled=True, sigma=sigma), seed=3)
    label = Action(0.1, 0.2)
    n = np.array([[a.steering - 0.1, a.throttle - 0.2]
                  for a in (noiser.perturb(label) for _ in range(20000))])
    assert np.allclose(np.cov(n.T), sigma, atol=0.003)
    assert np.allclose(n.mean(axis=0), 0.0, atol=0.005)
    assert label == Action(0.1, 0.2)


def test_noise_is_seeded_and_off_means_off():
    a, b = DartNoiser(), DartNoiser()
    s = DartSettings(enabled=True, sigma=((0.1, 0.0), (0.0, 0.1)))
    a.configure(s, seed=7)
    b.configure(s, seed=7)
    assert [a.perturb(Action(0, 0)) for _ in range(5)] == [b.perturb(Action(0, 0)) for _ in range(5)]
    a.configure(DartSettings(enabled=False, sigma=s.sigma))
    assert a.perturb(Action(0.3, 0.4)) == Action(0.3, 0.4)


def test_clipping_applies_to_what_is_executed():
    noiser = DartNoiser()
    noiser.configure(DartSettings(enabled=True, sigma=((1.0, 0.0), (0.0, 1.0))), seed=0)
    out = [noiser.perturb(Action(0.9, -0.9)) for _ in range(500)]
    vals = np.array([[a.steering, a.throttle] for a in out])
    assert vals.min() >= -1 and vals.max() <= 1 and (np.abs(vals) == 1).any()


@pytest.mark.parametrize("sigma", [[[1, 0.5], [0, 1]], [[-0.1, 0], [0, 0.1]], [[1, 0, 0]],
                                   [[1e308, 0], [0, 1e308]], [[1.5, 0], [0, 0.1]]])
def test_bad_sigma_is_refused(live, sigma):
    with live.client() as c:
        before = c.get("/api/dart").json()
        r = c.put("/api/dart", json={"enabled": True, "sigma": sigma})
        assert r.status_code == 422 and "sigma" in r.json()["detail"]
        assert c.get("/api/dart").json() == before


@pytest.mark.parametrize("body", ['{"alpha": Infinity}', '{"alpha": NaN}', '{"alpha": 1e9}',
                                  '{"sigma": [[Infinity, 0], [0, 0]]}',
                                  '{"iteration": 9223372036854775808}', '{"iteration": -1}',
                                  '{"seed": -1}', '{"enabled": "yes please"}'])
def test_values_that_could_not_be_used_later_are_refused_now(live, body):
    with live.client() as c:
        before = c.get("/api/dart").json()
        r = c.put("/api/dart", content=body, headers={"content-type": "application/json"})
        assert r.status_code == 422, r.text
        assert c.get("/api/dart").status_code == 200 and c.get("/api/dart").json() == before


def test_the_noiser_bounds_every_setting_whoever_sets_it():
    from app.dart_noise import DartSettingsError

    noiser = DartNoiser()
    for bad in (DartSettings(alpha=float("inf")), DartSettings(iteration=2**63),
                DartSettings(sigma=((float("nan"), 0.0), (0.0, 0.0))),
                DartSettings(sigma=((2.0, 0.0), (0.0, 0.0)))):
        with pytest.raises(DartSettingsError):
            noiser.configure(bad)
    assert noiser.settings == DartSettings()


def test_dart_api_round_trip_and_a_noisy_expert_recording(live):
    with live.client() as c:
        c.post("/api/robot/reset", json={"task": "traverse_hallway"})
        s = c.put("/api/dart", json={"enabled": True, "alpha": 2.0, "iteration": 1,
                                     "sigma": [[0.04, 0.0], [0.0, 0.0025]], "seed": 5}).json()
        assert s["enabled"] and s["iteration"] == 1 and s["sigma"] == [[0.04, 0.0], [0.0, 0.0025]]
        assert c.get("/api/dart").json()["alpha"] == 2.0
        c.post("/api/mode", json={"mode": "expert"})
        eid = c.post("/api/recording/start").json()["episode_id"]
        # until 30 frames are in (1.5 s at 20 Hz; longer on a loaded machine), not a fixed sleep
        deadline = time.monotonic() + 60
        while (c.get("/api/status").json()["recording"] or {}).get("frames", 0) < 30:
            assert time.monotonic() < deadline, "the expert's recording did not reach 30 frames"
            time.sleep(0.1)
        c.post("/api/recording/stop")
        c.put("/api/dart", json={"enabled": False, "iteration": 0})
        c.post("/api/mode", json={"mode": "manual"})
        ep = c.get(f"/api/episodes/{eid}").json()
    assert ep["dart_iteration"] == 1
    with DataDir(live.state.data.root).open_episode(eid) as view:
        frames = list(view.frames())
    labels = np.array([[f.label.steering, f.label.throttle] for f in frames])
    executed = np.array([[f.executed.steering, f.executed.throttle] for f in frames])
    assert len(frames) > 25 and not np.allclose(labels, executed)
    assert np.all(np.abs(executed) <= 1)
    assert frames[0].dart is not None and frames[0].dart.iteration == 1
    assert frames[0].dart.sigma == ((0.04, 0.0), (0.0, 0.0025))
    assert all(f.dart is None for f in frames[1:])
    assert {f.label.source for f in frames} == {"expert"}
