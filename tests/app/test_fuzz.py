"""Bad input gets a 4xx (or an error message on the socket) and changes nothing.

Property-based: schemathesis generates valid and invalid requests for every operation of
the server's own OpenAPI document; hypothesis generates raw bodies (any bytes, JSON with
NaN, huge numbers, deep nesting) and teleop socket messages. Example counts are bounded
so the suite stays quick; `bench/fuzz_bench.py` runs the same properties longer.
"""

from __future__ import annotations

import json
import math
import os
from collections import Counter

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.errors import Unsatisfiable
from websockets.sync.client import connect

from tests.app.conftest import TOKEN

EXAMPLES = int(os.environ.get("SMIL_FUZZ_EXAMPLES", "12"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None,
                suppress_health_check=list(HealthCheck))
HEADERS = {"Authorization": f"Bearer {TOKEN}"}
# routes whose valid requests would start long work or stream for ever: fuzzed invalid only
STREAMS = {"/api/jobs/{job_id}/events"}


def pose(live):
    return tuple(round(v, 9) for v in live.state.robot.pose())


@pytest.fixture(scope="module")
def schema(live):
    doc = httpx.get(f"{live.url}/openapi.json", headers=HEADERS).json()
    return schemathesis.openapi.from_dict(doc)


@pytest.fixture(autouse=True)
def idle_robot(live):
    with httpx.Client(base_url=live.url, headers=HEADERS) as c:
        c.post("/api/mode", json={"mode": "manual"})
    yield
    with httpx.Client(base_url=live.url, headers=HEADERS) as c:
        c.put("/api/estop", json={"engaged": False})
        c.put("/api/dart", json={"enabled": False, "sigma": [[0, 0], [0, 0]], "iteration": 0})
        c.post("/api/mode", json={"mode": "manual"})
        if c.get("/api/status").json()["recording"]:
            c.post("/api/recording/stop")


ANSWERS: Counter = Counter()  # (what was fuzzed, status) -> count, for SMIL_FUZZ_REPORT


@pytest.fixture(scope="module", autouse=True)
def fuzz_report(live):
    """With SMIL_FUZZ_REPORT=FILE, write how many inputs each route and message kind got
    and what it answered, and the control loop's timing meanwhile (docs/reliability.md)."""
    live.state.loop.timer = type(live.state.loop.timer)(window=100_000)
    yield
    path = os.environ.get("SMIL_FUZZ_REPORT")
    if path:
        by_route: dict = {}
        for (route, status), n in sorted(ANSWERS.items()):
            by_route.setdefault(route, {})[str(status)] = n
        timing = live.state.loop.timer.stats()
        with open(path, "w") as f:
            json.dump({"examples": EXAMPLES, "answers": by_route,
                       "loop": {"period_p99_ms": timing["period_p99_ms"], "hz": timing["hz"]}}, f,
                      indent=1)


def check_answer(r: httpx.Response, what: str) -> None:
    assert r.status_code < 500, f"{what}: {r.status_code} {r.text[:300]}"
    if r.status_code >= 400:
        detail = r.json()["detail"]
        assert isinstance(detail, str) and detail, what
        assert len(r.content) < 5000, f"{what}: a {len(r.content)}-byte error"


def operations(schema):
    for result in schema.get_all_operations():
        op = result.ok()
        if op is not None:
            yield op


def fuzz_operation(live, client, op, gen, path_parameters=None, state=lambda: None) -> int:
    """Send generated requests for one operation; how many were sent. After a refusal the
    robot's pose, and `state()` (what else must not change), are as they were."""
    sent = 0

    @FUZZ
    @given(case=op.as_strategy(generation_mode=gen, path_parameters=path_parameters))
    def run(case):
        nonlocal sent
        before, state_before = pose(live), state()
        kw = case.as_transport_kwargs(base_url=live.url, headers=HEADERS)
        headers = {k: v for k, v in (kw.get("headers") or {}).items() if k.lower() != "authorization"}
        try:
            r = client.request(kw["method"], kw["url"], params=kw.get("params"), json=kw.get("json"),
                               content=kw.get("data"), headers=headers)
        except httpx.InvalidURL:  # longer than any client sends (httpx stops at 64 KiB)
            return
        sent += 1
        ANSWERS[(f"{op.method.upper()} {op.path} ({gen.value})", r.status_code)] += 1
        check_answer(r, f"{op.method.upper()} {op.path} {kw.get('params')} {str(kw.get('json'))[:200]}")
        if r.status_code >= 400:
            assert pose(live) == before, f"{op.path}: refused, yet the robot moved"
            assert state() == state_before, f"{op.path}: refused, yet it changed something"

    try:
        run()
    except Unsatisfiable:  # nothing to get wrong: no parameters and no body
        assert gen == schemathesis.GenerationMode.NEGATIVE and sent == 0
    return sent


@pytest.mark.parametrize("mode", ["positive", "negative"])
def test_every_operation_answers_bad_and_good_input_without_a_500(live, schema, mode):
    gen = schemathesis.GenerationMode.NEGATIVE if mode == "negative" else \
        schemathesis.GenerationMode.POSITIVE
    tried = 0
    with httpx.Client(base_url=live.url, headers=HEADERS, timeout=10) as client:
        for op in operations(schema):
            if op.path not in STREAMS or mode == "negative":
                tried += fuzz_operation(live, client, op, gen)
    assert tried >= 20 * EXAMPLES // 2


def test_episode_routes_of_a_real_episode_refuse_what_does_not_fit_and_keep_it(live, schema):
    """The same with a recorded episode's id, so bodies and frame numbers reach the checks
    behind the model (a trim past the end, a frame that is not there): a refused edit leaves
    the episode as it was, an accepted one leaves it readable."""
    from tests.storage.helpers import record

    ep = record(live.state.data, n=20, task="to_classroom")

    def row():
        return live.state.data.catalog.episode(ep.id).model_dump(exclude={"updated_at"})

    with httpx.Client(base_url=live.url, headers=HEADERS, timeout=10) as client:
        for op in operations(schema):
            if "{episode_id}" in op.path:
                for gen in (schemathesis.GenerationMode.POSITIVE, schemathesis.GenerationMode.NEGATIVE):
                    fuzz_operation(live, client, op, gen, {"episode_id": ep.id}, state=row)
        client.patch(f"/api/episodes/{ep.id}", json={"deleted": False})
        assert client.get(f"/api/episodes/{ep.id}/series").status_code == 200
        used = client.get(f"/api/episodes/{ep.id}").json()["used_frames"]
        assert 0 <= used[0] < used[1] <= 20
        assert client.get(f"/api/episodes/{ep.id}/frames/{used[0]}.jpg").status_code == 200


JSON_ATOMS = (st.none() | st.booleans() | st.integers() | st.floats()
              | st.integers(min_value=10**300, max_value=10**400) | st.text(max_size=20))
JSON_VALUES = st.recursive(JSON_ATOMS, lambda c: st.lists(c, max_size=4)
                           | st.dictionaries(st.text(max_size=10), c, max_size=4), max_leaves=12)
BODY_ROUTES = [("PUT", "/api/teleop"), ("PUT", "/api/estop"), ("POST", "/api/task"),
               ("POST", "/api/mode"), ("POST", "/api/robot/reset"), ("PUT", "/api/dart"),
               ("POST", "/api/jobs"), ("POST", "/api/deploy"), ("POST", "/api/dart/apply")]


def raw_body(value) -> bytes:
    """JSON as Python writes it: NaN and Infinity included, where JSON has neither."""
    return json.dumps(value, allow_nan=True).encode()


@pytest.mark.parametrize(("method", "path"), BODY_ROUTES)
def test_raw_bodies_any_bytes_or_json_get_a_4xx_and_change_nothing(live, method, path):
    bodies = st.one_of(st.binary(max_size=64), JSON_VALUES.map(raw_body),
                       st.dictionaries(st.sampled_from(["task", "mode", "seed", "alpha", "sigma",
                                                        "max_throttle", "engaged", "iteration",
                                                        "kind", "checkpoint_id", "job_id"]),
                                       JSON_VALUES, max_size=3).map(raw_body),
                       st.just(b"[" * 5000 + b"]" * 5000))

    with httpx.Client(base_url=live.url, headers=HEADERS | {"content-type": "application/json"},
                      timeout=10) as client:
        @FUZZ
        @given(body=bodies)
        def run(body):
            before, dart = pose(live), client.get("/api/dart").json()
            r = client.request(method, path, content=body)
            ANSWERS[(f"{method} {path} (raw body)", r.status_code)] += 1
            check_answer(r, f"{method} {path} {body[:80]!r}")
            if r.status_code >= 400:
                assert pose(live) == before
                assert client.get("/api/dart").json() == dart
            assert client.get("/api/health").status_code == 200  # the connection stays good

        run()


def test_a_huge_body_is_refused_without_being_echoed(live):
    with httpx.Client(base_url=live.url, headers=HEADERS, timeout=30) as c:
        r = c.put("/api/teleop", content=b'{"max_throttle": "' + b"x" * 10_000_000 + b'"}',
                  headers={"content-type": "application/json"})
        assert r.status_code == 413 and len(r.content) < 1000


TELEOP_MESSAGES = st.one_of(
    JSON_VALUES.map(lambda v: json.dumps(v, allow_nan=True)),
    st.dictionaries(st.sampled_from(["steering", "throttle", "take_over"]), JSON_VALUES,
                    max_size=3).map(lambda v: json.dumps(v, allow_nan=True)),
    st.text(max_size=50), st.binary(max_size=50),
    st.integers(min_value=1, max_value=3000).map(lambda n: "[" * n + "]" * n),
    st.integers(min_value=1, max_value=5000).map(lambda n: '{"steering": 1' + "0" * n + "}"))


def _refused(message) -> bool:
    """Whether the server must refuse this message (everything but a valid command)."""
    if isinstance(message, bytes):
        return True
    try:
        msg = json.loads(message)
    except (ValueError, RecursionError):
        return True
    if not isinstance(msg, dict) or set(msg) != {"steering", "throttle"}:
        return not (isinstance(msg, dict) and msg == {"take_over": True})
    return not all(isinstance(v, int | float) and not isinstance(v, bool)
                   and (not isinstance(v, float) or math.isfinite(v)) and -1 <= v <= 1
                   for v in msg.values())


def test_teleop_socket_answers_every_bad_message_and_stays_open(live):
    with connect(f"{live.ws_url}/ws/teleop?token={TOKEN}", open_timeout=5) as sock:
        @settings(FUZZ, max_examples=EXAMPLES * 10)
        @given(message=TELEOP_MESSAGES)
        def run(message):
            if not _refused(message):
                return
            before = pose(live)
            refused = live.state.teleop.refused
            sock.send(message)
            while (reply := json.loads(sock.recv(timeout=5)))["type"] != "error":
                pass
            ANSWERS[("WS /ws/teleop (" + ("binary" if isinstance(message, bytes) else "text") + ")",
                     "error message")] += 1
            assert reply["detail"] and len(reply["detail"]) < 300
            assert live.state.teleop.refused == refused + 1
            assert pose(live) == before

        run()
        sock.send(json.dumps({"steering": 0.0, "throttle": 0.0}))  # still a working socket
        assert json.loads(sock.recv(timeout=5))["type"] == "status"


def test_a_patch_with_one_edit_that_does_not_fit_changes_nothing(live):
    from tests.storage.helpers import record

    ep = record(live.state.data, n=20, task="to_hallway")
    with httpx.Client(base_url=live.url, headers=HEADERS) as c:
        r = c.patch(f"/api/episodes/{ep.id}", json={"trim_start": 2, "ops": [
            {"op": "notes", "text": "kept?"}, {"op": "mark-env", "frame": 999}]})
        assert r.status_code == 422 and "999" in r.json()["detail"]
        after = c.get(f"/api/episodes/{ep.id}").json()
    assert (after["trim_start"], after["notes"], after["env_change"]) == (0, "", None)
