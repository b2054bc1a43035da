"""Cameras for robots that do not render their own view: connect, read the latest frame
(never waiting for a new one), disconnect."""

from __future__ import annotations

import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from app.robots.base import CameraFrame


class Camera(ABC):
    @abstractmethod
    def connect(self) -> None: ...

    @abstractmethod
    def read_latest(self) -> CameraFrame: ...

    @abstractmethod
    def disconnect(self) -> None: ...


class OpenCVCamera(Camera):
    """A USB camera through OpenCV (the `create2-camera` extra). A thread grabs frames as
    the camera delivers them; `read_latest` hands out the newest at once."""

    def __init__(self, device: int | str, width: int = 320, height: int = 240):
        self.device, self.width, self.height = device, width, height
        self._latest: CameraFrame | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def connect(self) -> None:
        try:
            import cv2
        except ImportError as e:
            raise RuntimeError("the Create 2's USB camera needs OpenCV: pip install "
                               "'smil-studio[create2-camera]' (or opencv-python-headless)") from e
        self._cv2 = cv2
        self._cap = cv2.VideoCapture(self.device)
        if not self._cap.isOpened():
            raise RuntimeError(f"camera {self.device!r} did not open")
        self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
        self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
        self._thread = threading.Thread(target=self._grab, name="camera", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + 5.0
        while self._latest is None and time.monotonic() < deadline:
            time.sleep(0.01)
        if self._latest is None:
            raise RuntimeError(f"camera {self.device!r} opened but sent no frame in 5 s")

    def _grab(self) -> None:
        seq = 0
        while not self._stop.is_set():
            ok, bgr = self._cap.read()
            if not ok:
                time.sleep(0.01)
                continue
            rgb = self._cv2.cvtColor(bgr, self._cv2.COLOR_BGR2RGB)
            if rgb.shape[:2] != (self.height, self.width):
                rgb = self._cv2.resize(rgb, (self.width, self.height), interpolation=self._cv2.INTER_AREA)
            seq += 1
            self._latest = CameraFrame(seq, time.time_ns(), np.ascontiguousarray(rgb))

    def read_latest(self) -> CameraFrame:
        if self._latest is None:
            raise RuntimeError("the camera is not connected")
        return self._latest

    def disconnect(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
            self._cap.release()


class RenderedCamera(Camera):
    """Renders a simulator map at a pose the caller supplies: the camera of an emulated
    Create 2 (its true pose on the map), so the whole stack can run without hardware."""

    def __init__(self, render: Callable[[tuple[float, float, float]], np.ndarray],
                 pose: Callable[[], tuple[float, float, float]]):
        self._render, self._pose = render, pose
        self._seq = 0

    def connect(self) -> None:
        pass

    def read_latest(self) -> CameraFrame:
        self._seq += 1
        return CameraFrame(self._seq, time.time_ns(), self._render(self._pose()))

    def disconnect(self) -> None:
        pass
