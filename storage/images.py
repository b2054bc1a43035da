"""How a recorded JPEG becomes a policy's input: the one preprocessing step that training
views, the robot-side runtime and closed-loop evaluation share, so all three see the same
pixels. Imports no catalog: the runtime on the robot needs only this."""

from __future__ import annotations

import numpy as np
import simplejpeg
from PIL import Image


def resize(rgb: np.ndarray, w: int, h: int) -> np.ndarray:
    """(H, W, 3) uint8 to (h, w, 3): bilinear, as every path here resizes."""
    if rgb.shape[0] == h and rgb.shape[1] == w:
        return rgb
    return np.asarray(Image.fromarray(rgb).resize((w, h), Image.BILINEAR))


def jpeg_size(jpeg: bytes) -> tuple[int, int]:
    """(width, height) from the JPEG's header, without decoding it."""
    h, w, *_ = simplejpeg.decode_jpeg_header(jpeg)
    return w, h


def decode_resize(jpeg: bytes, w: int, h: int) -> np.ndarray:
    """JPEG to (h, w, 3) uint8, exactly as the training views store it."""
    # libjpeg-turbo scales by 1/2, 1/4, 1/8 while decoding; the rest is a bilinear resize
    return resize(simplejpeg.decode_jpeg(jpeg, colorspace="RGB", min_width=w, min_height=h), w, h)
