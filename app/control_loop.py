"""The control loop: a fixed-rate thread that reads the camera, asks the current source for
a command, sends it to the robot and hands the frame to the recorder.

It never waits on disk or on a client: frames go to viewers through the camera hub's
latest-frame slots and to disk through the recorder's bounded queue.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import simplejpeg

from app.camera_hub import CameraHub, EncodedFrame
from app.cycle_timer import CycleTimer
from app.dart_noise import DartNoiser
from app.episode_ops import Delete, Notes
from app.policy import Observation, PolicySlot, PolicySource
from app.robots.base import Robot
from app.status import (
    MODES,
    CommandValue,
    DartStatus,
    EndedEpisode,
    LoopSnapshot,
    LoopTiming,
    Mode,
    RecordingStatus,
    TakeoverStatus,
)
from app.takeover import Takeover
from app.task_watch import OUTCOME_WORDS, TaskEnd, TaskWatch
from app.teleop import Teleop
from errors import SmilError, UsageError
from sim.actions import STOP, Action
from sim.expert import Expert, make_expert
from sim.tasks import TASK_INDEX
from storage.datadir import DataDir
from storage.models import Episode
from storage.recorder import Recorder, RecordingFailed
from storage.schema import JPEG_QUALITY, Command, EpisodeMeta, FrameRecord

log = logging.getLogger(__name__)
SOURCE_OF_MODE: dict[Mode, str] = {"manual": "human", "expert": "expert", "autonomous": "policy"}
MIN_EPISODE_S = 0.5  # of frames: a shorter recording (keys pressed in a row) is set aside


class ModeError(SmilError, ValueError):
    """A mode the robot cannot be put in now (HTTP 409)."""


class RecordingError(SmilError, RuntimeError):
    """The disk refused the recording (HTTP 507): full, unwritable."""


@dataclass(frozen=True)
class RecordingState:
    episode_id: str
    task: str
    frames: int
    dropped: int
    started: float  # time.monotonic()
    time_limit_s: float | None = None  # the task's, where its rules end the recording
    task_time_s: float | None = None  # simulated time under the task's rules


class ManualSource:
    def __init__(self, teleop: Teleop):
        self.teleop = teleop

    def decide(self, obs: Observation) -> Action:
        return self.teleop.current()[0]


class ExpertSource:
    """The simulator's scripted expert for the current task, from wherever the robot is."""

    def __init__(self, expert: Expert):
        self.expert = expert

    def decide(self, obs: Observation) -> Action:
        return self.expert.act(obs.pose)


class ControlLoop:
    def __init__(self, robot: Robot, teleop: Teleop, hub: CameraHub, data: DataDir,
                 rate_hz: float = 20.0, jpeg_quality: int = JPEG_QUALITY):
        if rate_hz <= 0:
            raise UsageError(f"control rate must be positive, got {rate_hz}")
        self.robot, self.teleop, self.hub, self.data = robot, teleop, hub, data
        self.period = 1.0 / rate_hz
        self.jpeg_quality = jpeg_quality
        self.timer = CycleTimer()
        self.mode: Mode = "manual"
        self.task = "traverse_hallway"
        self._source = ManualSource(teleop)
        self._lock = threading.Lock()  # guards mode, source and recorder swaps
        self._recorder: Recorder | None = None
        self._recording_started = 0.0
        self._running = False
        self._thread: threading.Thread | None = None
        self.last_action = Action(0.0, 0.0)
        self.last_label = Action(0.0, 0.0)
        self.takeover = Takeover(teleop.clock)  # the driver's takeovers in autonomous mode
        self._last_takeover: tuple[str, Action, Action | None] | None = None  # driver, policy, person
        self.cycles = 0
        self.dart = DartNoiser()
        self._dart_written = -1  # the noise version last written to the recording
        self.policy = PolicySlot()
        self.estopped = False  # the emergency stop: held until released, in every mode
        self._last_seq: int | None = None
        self.stale_frames = 0  # camera frames handed back a second time (seq repeated)
        self.recording_error: str | None = None  # why the last recording stopped by itself
        self._watch: TaskWatch | None = None  # the task's rules over the recording (simulator)
        self.last_episode: EndedEpisode | None = None  # the recording that ended last

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self) -> None:
        self._running = True
        self._thread = threading.Thread(target=self._run, name="control-loop", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._running = False
        if self._thread:
            self._thread.join(timeout=5)
        if self._recorder is not None:
            self.stop_recording("stopped")
        self.robot.stop()

    # -- what the API changes ------------------------------------------------------------------
    def set_estop(self, engaged: bool) -> None:
        """Engaged: the robot stops now and every cycle sends a stop until released,
        whatever the mode, the DART noise or the driver say."""
        self.estopped = engaged
        if engaged:
            self.robot.stop()
            log.warning("emergency stop engaged")
        else:
            log.info("emergency stop released")

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
        self._switch(mode, self.task)

    def _switch(self, mode: str, task: str) -> None:
        """Build the new source first (an expert plans its field: tens of ms), then swap
        it in under the lock, so the loop never waits on the planning."""
        source = self._make_source(mode, task)
        with self._lock:
            if mode == "autonomous" and self.mode != "autonomous":
                self.takeover.reset()
            self._source, self.mode, self.task = source, mode, task

    def set_task(self, task: str) -> Episode | None:
        """Switch the task. A recording in progress ends and the next one starts under the
        new task, so every episode holds one task (relabel in review to change that)."""
        if task not in TASK_INDEX:
            raise ValueError(f"unknown task {task!r}")
        if self.mode == "autonomous" and self.policy.current is not None:
            _check_trained(self.policy.current, task)  # before a recording is ended for it
        switching = self._recorder is not None and task != self.task
        finished = self.stop_recording("task_switched") if switching else None
        self._switch(self.mode, task)
        if switching:
            self.start_recording()
        return finished

    def reset_robot(self, task: str | None = None, seed: int | None = None):
        """Simulator only: put the robot at the (current) task's start pose."""
        if not self.robot.can_reset:
            raise ModeError(f"the {self.robot.kind} robot cannot be moved by software")
        if task is not None:
            self.set_task(task)
        pose = self.robot.reset_to(self.task, seed)
        self._switch(self.mode, self.task)  # an expert replans from the new pose
        return pose

    def _make_source(self, mode: str, task: str):
        if mode == "manual":
            return ManualSource(self.teleop)
        if mode == "expert":
            if self.robot.world is None:  # the expert plans on the map the robot drives
                raise ModeError(f"the scripted expert needs the simulator, not {self.robot.kind}")
            expert = make_expert(self.robot.world, task)
            expert.reset(self.robot.pose())
            return ExpertSource(expert)
        if self.policy.current is None:
            raise ModeError("no policy is deployed: train one and deploy it first")
        _check_trained(self.policy.current, task)
        return self.policy.current

    def deploy(self, source: PolicySource) -> None:
        """Put a loaded policy in the slot and drive with it (mode autonomous)."""
        _check_trained(source, self.task)
        self.policy.put(source)
        self._switch("autonomous", self.task)

    def rollback(self) -> PolicySource:
        if self.mode == "autonomous" and self.policy.previous is not None:
            _check_trained(self.policy.previous, self.task)
        source = self.policy.rollback()
        if self.mode == "autonomous":
            self._switch("autonomous", self.task)
        return source

    def start_recording(self, task: str | None = None) -> str:
        if task is not None and task != self.task:
            self.set_task(task)
        if self._recorder is not None:
            raise ModeError(f"already recording {self._recorder.meta.id}")
        start_ns = time.time_ns()
        noted = self.robot.new_episode(seed=start_ns % 2**32)  # e.g. a new look in the simulator
        if self.mode == "autonomous" and self.policy.current is not None:
            noted = {**noted, "checkpoint": self.policy.current.checkpoint_id}  # whose corrections
        meta = EpisodeMeta(id=self.data.new_episode_id(self.task), task=self.task,
                           task_index=TASK_INDEX[self.task], mode=self.mode, robot=self.robot.kind,
                           map=self.robot.map_name, start_time_ns=start_ns,
                           dart_iteration=self.dart.settings.iteration, extra=noted)
        try:
            rec = self.data.start_recording(meta, period_s=self.period)
        except OSError as e:
            raise RecordingError(f"cannot start recording in {self.data.episodes_dir}: "
                                 f"{e.strerror or e}") from None
        self.recording_error = None
        world = self.robot.world
        watch = None if world is None else TaskWatch(world, self.task, self.robot.pose(),
                                                     self.robot.collisions, self.period)
        with self._lock:
            self._recorder, self._watch = rec, watch
            self._dart_written = -1
            self._recording_started = time.monotonic()
            self.takeover.new_episode()  # the count is per episode
        return meta.id

    def stop_recording(self, outcome: str | None = "stopped") -> Episode:
        with self._lock:
            rec, self._recorder, self._watch = self._recorder, None, None
        if rec is None:
            raise ModeError("not recording" + (f" (it stopped: {self.recording_error})"
                                               if self.recording_error else ""))
        try:
            return self._finished(rec, outcome)  # in the caller's thread
        except RecordingFailed as e:
            self._salvage_later(e)
            raise RecordingError(f"{e}; the frames written so far are kept") from None

    def _finished(self, rec: Recorder, outcome: str | None, by: str = "person") -> Episode:
        """Close and catalogue the recording; one shorter than MIN_EPISODE_S is set aside
        (soft-deleted, restorable): a key pressed twice is not a demonstration."""
        ep = self.data.finish_recording(rec, outcome)
        discarded = ep.frames * self.period < MIN_EPISODE_S
        if discarded:
            ep = self.data.edit(ep.id, Delete(), Notes(f"set aside: shorter than {MIN_EPISODE_S} s"))
        self.last_episode = EndedEpisode(episode_id=ep.id, task=ep.task, outcome=outcome,
                                         frames=ep.frames, duration_s=round(ep.duration_s, 2),
                                         ended_by=by, discarded=discarded,
                                         why=OUTCOME_WORDS.get(outcome or "") if by == "task" else None)
        return ep

    def _end_by_rule(self, rec: Recorder, end: TaskEnd) -> None:
        """The task's rules ended the episode: stop recording now, close the file in the
        background (the loop never waits on disk)."""
        with self._lock:
            if self._recorder is not rec:
                return
            self._recorder, self._watch = None, None
        log.info("%s ended by its task: %s at %.1f s", rec.meta.id, end.outcome, end.t)

        def finish():
            try:
                self._finished(rec, end.outcome, by="task")
            except RecordingFailed as e:
                self._salvage_later(e)
        threading.Thread(target=finish, name="recording-ended", daemon=True).start()

    def _recording_failed(self, rec: Recorder) -> None:
        """The writer stopped by itself (a full disk): stop the recording now, say why on
        the status, and salvage what was written in the background."""
        with self._lock:
            if self._recorder is not rec:
                return
            self._recorder = None
        self.recording_error = f"{rec.meta.id}: {rec.error}"
        log.error("recording stopped: %s (the frames written so far are kept)", self.recording_error)

        def finish():
            try:
                self.data.finish_recording(rec, "failed")
            except RecordingFailed as e:
                self._salvage_later(e)
        threading.Thread(target=finish, name="recording-failed", daemon=True).start()

    def _salvage_later(self, e: RecordingFailed) -> None:
        """Turn the .part into a catalogued episode now if the disk allows; else opening the
        data folder next time does."""
        try:
            self.data.recover()
        except Exception:
            log.exception("salvaging %s failed; it stays for the next start", e.part)

    def recording(self) -> RecordingState | None:
        rec = self._recorder
        if rec is None:
            return None
        watch = self._watch
        return RecordingState(rec.meta.id, rec.meta.task, rec.accepted, rec.dropped,
                              self._recording_started,
                              None if watch is None else watch.time_limit,
                              None if watch is None else round(watch.t, 2))

    def snapshot(self) -> LoopSnapshot:
        """The loop's status now: mode, task, recording, timing, last commands, DART, policy."""
        with self._lock:
            mode, task = self.mode, self.task
        rec = self.recording()
        timing = self.timer.stats()
        return LoopSnapshot(
            mode=mode, estop=self.estopped, task=task, task_index=TASK_INDEX[task],
            recording=None if rec is None else RecordingStatus(
                episode_id=rec.episode_id, task=rec.task, frames=rec.frames, dropped=rec.dropped,
                duration_s=round(time.monotonic() - rec.started, 2),
                time_limit_s=rec.time_limit_s, task_time_s=rec.task_time_s),
            last_episode=self.last_episode,
            recording_error=self.recording_error,
            loop=LoopTiming(**timing, target_hz=round(1 / self.period, 3)),
            command=CommandValue(steering=self.last_action.steering, throttle=self.last_action.throttle),
            label=CommandValue(steering=self.last_label.steering, throttle=self.last_label.throttle),
            dart=DartStatus(enabled=self.dart.settings.enabled, iteration=self.dart.settings.iteration),
            policy=self.policy.describe(),
            takeover=self._takeover_status() if mode == "autonomous" else None,
            stale_frames=self.stale_frames)

    # -- the loop ------------------------------------------------------------------------------
    def executed(self, label: Action, mode: str) -> Action:
        """What the robot executes for this cycle's label. A stop is a stop: the emergency
        stop, and a supervisor that commands none (no driver, the deadman expired, an expert
        with nothing to do) get no DART noise. A policy's command is executed as it is.
        The throttle limit bounds what is executed, noise included."""
        if self.estopped or not label.is_finite():
            return STOP
        if mode != "autonomous" and label != STOP:
            label = self.dart.perturb(label)
        limit = self.teleop.max_throttle
        return Action(label.steering, max(-limit, min(limit, label.throttle)))

    def _run(self) -> None:
        next_t = time.perf_counter()
        while self._running:
            try:
                self._cycle()
            except Exception:  # a bad cycle must not kill the robot's loop
                log.exception("control cycle failed; stopping the robot")
                self.robot.stop()
            next_t += self.period
            delay = next_t - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.perf_counter()  # fell behind: do not try to catch up

    def _cycle(self) -> None:
        t = self.timer
        t.start_cycle()
        with t.section("camera"):
            frame = self.robot.read_latest_frame()
            pose = self.robot.pose()
            env = self.robot.environment() or "hallway"
        with t.section("encode"):
            jpeg = simplejpeg.encode_jpeg(frame.rgb, self.jpeg_quality)
            self.hub.publish(EncodedFrame(frame.seq, frame.capture_ns, jpeg))
        with self._lock:
            source, mode, task, rec = self._source, self.mode, self.task, self._recorder
            watch = self._watch
        if frame.seq == self._last_seq:
            self.stale_frames += 1  # the camera had nothing new: the same image again
        self._last_seq = frame.seq
        with t.section("decide"):
            label = source.decide(Observation(pose, jpeg, task))
            policy = intervening = None
            if mode == "autonomous":  # the driver may take over (app/takeover.py)
                policy, label, intervening = label, *self._takeover(label)
            # a takeover is driven as in manual mode: DART noise and the limit apply
            action = self.executed(label, "manual" if intervening else mode)
        with t.section("act"):
            self.robot.send_command(action, self.period)
        with t.section("record"):
            if rec is not None and rec.error is not None:
                self._recording_failed(rec)
            elif rec is not None:
                src = "human" if intervening else SOURCE_OF_MODE[mode]
                noise = None
                if self.dart.version != self._dart_written:
                    noise, self._dart_written = self.dart.settings.noise_record(), self.dart.version
                rec.put(FrameRecord(time.time_ns(), jpeg,
                                    Command(label.steering, label.throttle, src),
                                    Command(action.steering, action.throttle, src), task,
                                    TASK_INDEX[task], env, pose, noise, frame.capture_ns,
                                    None if policy is None else Command(policy.steering,
                                                                        policy.throttle, "policy"),
                                    intervening))
                end = None if watch is None else watch.step(self.robot.pose(), self.robot.collisions)
                if end is not None:
                    self._end_by_rule(rec, end)
        self.last_action, self.last_label = action, label
        self.cycles += 1
        t.cycle_done()

    def _takeover(self, policy: Action) -> tuple[Action, bool]:
        """This cycle's label in autonomous mode and whether the driver overrides the policy;
        the status's view of both commands."""
        person, alive = self.teleop.current()
        d = self.takeover.decide(person, alive, policy)
        if d.started:
            log.info("the driver took over from the policy (intervention %d)",
                     self.takeover.interventions)
        self._last_takeover = (d.driver, policy, person if alive else None)  # one assignment
        return d.label, d.driver == "person"

    def _takeover_status(self) -> TakeoverStatus | None:
        """Built when the status is asked for, not every cycle."""
        last = self._last_takeover
        if last is None:
            return None
        driver, policy, person = last
        return TakeoverStatus(
            driver=driver, interventions=self.takeover.interventions,
            policy=CommandValue(steering=policy.steering, throttle=policy.throttle),
            person=None if person is None else CommandValue(steering=person.steering,
                                                            throttle=person.throttle))


def _check_trained(source: PolicySource, task: str) -> None:
    """A policy drives only the tasks it was trained on (a head never trained, or a task
    input never seen, gives commands with no meaning)."""
    if task not in source.tasks:
        raise ModeError(f"the policy {source.checkpoint_id} was not trained on {task} (it drives "
                        f"{', '.join(source.tasks)}): pick one of those, or train with {task}'s "
                        "episodes")
