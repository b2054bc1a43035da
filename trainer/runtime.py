"""The robot-side policy: load a checkpoint (or its TorchScript / ONNX export), take a
camera frame and a task, return an action, with exactly the preprocessing of training
(`storage.images.decode_resize` on the recorded JPEG; no catalog is imported)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import simplejpeg
import torch
import torch.nn as nn

from errors import UsageError
from sim.actions import Action
from sim.tasks import TASK_INDEX, TASKS, check_task_names
from storage.images import decode_resize
from storage.schema import JPEG_QUALITY
from trainer.checkpoint import LoadedCheckpoint, load_checkpoint
from trainer.precision import PRECISIONS, check_precision, cpu_autocast

BACKENDS = ("eager", "torchscript", "onnx")


class ExportWrapper(nn.Module):
    """uint8 NHWC images and task indices in, clipped actions out: what gets exported."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, images: torch.Tensor, task: torch.Tensor) -> torch.Tensor:
        x = images.permute(0, 3, 1, 2).float() / 255.0
        actions, _ = self.net(x, task)
        return actions.clamp(-1.0, 1.0)


class PolicyRuntime:
    """`mirror_tasks`: tasks whose command is the mean of the network's on the frame and on
    its mirror image (that one's steering negated back): a second opinion at the cost of a
    forward, for networks trained with those tasks' images mirrored. Where the two opinions
    are two different choices their mean is neither, so it is asked for by task; measured,
    it helped one network on some tasks and hurt it on others, and did not help an
    ensemble (docs/results.md, session 35).

    `precision` (eager backend): fp32, or bf16 mixed precision on the CPU, about twice the
    batched forward's speed where the CPU computes bf16 natively (trainer/precision.py)."""

    def __init__(self, ckpt: LoadedCheckpoint, backend: str = "eager", export_path: Path | None = None,
                 mirror_tasks: tuple[str, ...] = (), precision: str = "fp32"):
        if backend not in BACKENDS:
            raise UsageError(f"unknown backend {backend!r}; expected one of {', '.join(BACKENDS)}")
        check_precision(precision)
        if precision != "fp32" and backend != "eager":
            raise UsageError(f"precision {precision!r}: the eager backend runs "
                             f"{' or '.join(PRECISIONS)}, the exported ones fp32")
        self.precision = precision
        self.mirror_tasks = check_task_names(mirror_tasks, "tasks to mirror")
        self.ckpt = ckpt
        self.backend = backend
        self._mirrored = np.array([t in self.mirror_tasks for t in TASKS])  # by task index
        self.width, self.height = ckpt.config.input_size
        self._wrapper = ExportWrapper(ckpt.model()).eval()
        self._infer = {"eager": self._eager, "torchscript": self._eager,
                       "onnx": self._onnx}[backend]
        if backend == "torchscript":
            self._wrapper = torch.jit.load(str(export_path)) if export_path else \
                torch.jit.trace(self._wrapper, _example(self))
        elif backend == "onnx":
            import onnxruntime as ort

            if export_path is None:
                raise UsageError("the onnx backend runs an exported file: pass its path")
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = torch.get_num_threads()
            self._session = ort.InferenceSession(str(export_path), opts,
                                                 providers=["CPUExecutionProvider"])

    @classmethod
    def load(cls, checkpoint: Path | str, backend: str = "eager",
             export_path: Path | str | None = None, mirror_tasks: tuple[str, ...] = (),
             precision: str = "fp32") -> PolicyRuntime:
        return cls(load_checkpoint(checkpoint), backend, Path(export_path) if export_path else None,
                   mirror_tasks, precision)

    @property
    def metadata(self) -> dict:
        return {"config": self.ckpt.config.to_dict(), "preprocess": self.ckpt.preprocess,
                "tasks": self.ckpt.tasks, "metrics": self.ckpt.metrics}

    def preprocess(self, jpeg: bytes | None = None, rgb: np.ndarray | None = None) -> np.ndarray:
        """The model's input for one frame. An RGB frame is JPEG-encoded first, as the
        recorder does, so the policy sees what training saw."""
        if jpeg is None:
            if rgb is None:
                raise ValueError("give a JPEG or an RGB frame")
            jpeg = simplejpeg.encode_jpeg(np.ascontiguousarray(rgb), JPEG_QUALITY)
        return decode_resize(jpeg, self.width, self.height)

    def act(self, task: str | int, jpeg: bytes | None = None, rgb: np.ndarray | None = None) -> Action:
        t = TASK_INDEX[task] if isinstance(task, str) else int(task)
        a = self.act_batch(self.preprocess(jpeg, rgb)[None], np.array([t]))[0]
        return Action(float(a[0]), float(a[1]))

    def act_batch(self, images: np.ndarray, tasks: np.ndarray) -> np.ndarray:
        """(N, H, W, 3) uint8 preprocessed images and (N,) task indices -> (N, 2) actions."""
        tasks = np.require(tasks, np.int64, ["C", "W"])
        which = np.flatnonzero(self._mirrored[tasks]) if self.mirror_tasks else ()
        if not len(which):
            return self._infer(np.require(images, np.uint8, ["C", "W"]), tasks)
        # one forward: the frames, then the mirror images of those whose task asks for it (the
        # others' commands are as without, to the float rounding of a larger batch)
        both = np.concatenate([images, images[which, :, ::-1]]).astype(np.uint8, copy=False)
        out = self._infer(both, np.concatenate([tasks, tasks[which]]))
        actions, mirrored = out[: len(tasks)].copy(), out[len(tasks):]
        actions[which, 0] = (actions[which, 0] - mirrored[:, 0]) / 2
        actions[which, 1] = (actions[which, 1] + mirrored[:, 1]) / 2
        return actions

    @torch.inference_mode()
    def _eager(self, images, tasks):
        with cpu_autocast(self.precision):
            out = self._wrapper(torch.from_numpy(images), torch.from_numpy(tasks))
        return out.float().numpy()

    def _onnx(self, images, tasks):
        return self._session.run(None, {"images": images, "task": tasks})[0]


def _example(rt: PolicyRuntime):
    return (torch.zeros((1, rt.height, rt.width, 3), dtype=torch.uint8),
            torch.zeros((1,), dtype=torch.int64))


def export_torchscript(checkpoint: Path | str, out: Path | str) -> Path:
    rt = PolicyRuntime.load(checkpoint)
    traced = torch.jit.trace(rt._wrapper, _example(rt))
    torch.jit.save(traced, str(out), _extra_files={"smil.json": json.dumps(rt.metadata)})
    return Path(out)


def export_onnx(checkpoint: Path | str, out: Path | str) -> Path:
    rt = PolicyRuntime.load(checkpoint)
    torch.onnx.export(rt._wrapper, _example(rt), str(out), input_names=["images", "task"],
                      output_names=["actions"], dynamic_axes={"images": {0: "n"}, "task": {0: "n"},
                                                              "actions": {0: "n"}},
                      opset_version=17, dynamo=False)
    import onnx

    model = onnx.load(str(out))
    entry = model.metadata_props.add()
    entry.key, entry.value = "smil", json.dumps(rt.metadata)
    onnx.save(model, str(out))
    return Path(out)
