"""Teleop commands from the browser: validation, the deadman, and the driver's lease."""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable

from errors import SmilError
from sim.actions import Action

DEADMAN_S = 0.3


class CommandError(SmilError, ValueError):
    pass


class NotDriver(SmilError):
    """A change to the robot from a page that does not drive it."""


CLIENT_HEADER = "X-Smil-Client"  # the page's teleop client id, sent with its API requests


MAX_MESSAGE_CHARS = 1024  # a command is ~40 characters


def decode_message(text: str) -> object:
    """The JSON of one teleop message; CommandError for anything that is not small JSON."""
    if len(text) > MAX_MESSAGE_CHARS:
        raise CommandError(f"message of {len(text)} characters; at most {MAX_MESSAGE_CHARS}")
    try:
        return json.loads(text)
    except (ValueError, RecursionError):  # bad JSON, an int too long to convert, deep nesting
        raise CommandError("not JSON: send {\"steering\": s, \"throttle\": v}") from None


def parse_command(msg: object) -> Action:
    """A valid {"steering", "throttle"} in [-1, 1]; CommandError saying what is wrong."""
    if not isinstance(msg, dict):
        raise CommandError("expected a JSON object {\"steering\": s, \"throttle\": v}")
    unknown = set(msg) - {"steering", "throttle"}
    if unknown:
        raise CommandError(f"unknown keys: {', '.join(sorted(unknown))}")
    values = []
    for key in ("steering", "throttle"):
        v = msg.get(key)
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise CommandError(f"{key} must be a number, got {_short(v)}")
        if isinstance(v, float) and not math.isfinite(v):
            raise CommandError(f"{key} must be finite, got {v}")
        if not -1 <= v <= 1:  # before any float(): an int of 400 digits overflows one
            raise CommandError(f"{key} must be in [-1, 1], got {_short(v)}")
        values.append(float(v))
    return Action(*values)


def _short(v: object, limit: int = 40) -> str:
    if isinstance(v, int) and abs(v) >= 10**limit:  # str() of it is slow, and long
        return f"an integer of about {int(v.bit_length() * 0.30103) + 1} digits"
    text = repr(v)
    return text if len(text) <= limit else text[:limit] + "…"


class Teleop:
    """The latest human command and who may send it. Thread-safe: the server writes, the
    control loop reads. A command older than DEADMAN_S, or none, reads as a stop."""

    def __init__(self, max_throttle: float = 1.0, clock: Callable[[], float] = time.monotonic):
        self._clock = clock  # seconds; the deadman's time (a test's clock in the tests)
        self._lock = threading.Lock()
        self._action = Action(0.0, 0.0)
        self._at = -math.inf  # never
        self._driver: str | None = None
        self.max_throttle = max_throttle
        self.refused = 0
        self.accepted = 0

    @property
    def clock(self) -> Callable[[], float]:
        return self._clock

    def claim(self, client_id: str, take_over: bool = False) -> bool:
        """Become the driver if nobody is, or by taking over explicitly."""
        with self._lock:
            if self._driver is None or take_over or self._driver == client_id:
                if self._driver != client_id:
                    self._action, self._at = Action(0.0, 0.0), -math.inf
                self._driver = client_id
                return True
            return False

    def release(self, client_id: str) -> None:
        with self._lock:
            if self._driver == client_id:
                self._driver = None
                self._action, self._at = Action(0.0, 0.0), -math.inf  # socket closed: stop

    def driver(self) -> str | None:
        with self._lock:
            return self._driver

    def check_may_change(self, client: str | None) -> None:
        """Mode, task, recording, reset, deploy and DART belong to the driver: a page that
        watches (its client id is not the driver's) is refused. A request that names no
        page (a script, the command line) acts as an operator, like the token it holds."""
        with self._lock:
            driver = self._driver
        if client is not None and driver is not None and client != driver:
            raise NotDriver("someone else is driving: press Take over to change the robot")

    def submit(self, client_id: str, action: Action) -> bool:
        """Store a validated command from a client; False if it is not the driver."""
        with self._lock:
            if client_id != self._driver:
                return False
            limit = self.max_throttle  # enforced here, whatever the page sends
            self._action = Action(action.steering, max(-limit, min(limit, action.throttle)))
            self._at = self._clock()
            self.accepted += 1
            return True

    def refuse(self) -> None:
        with self._lock:
            self.refused += 1

    def current(self) -> tuple[Action, bool]:
        """(command, alive): a stop when the deadman has expired."""
        now = self._clock()
        with self._lock:
            if self._driver is None or now - self._at > DEADMAN_S:
                return Action(0.0, 0.0), False
            return self._action, True
