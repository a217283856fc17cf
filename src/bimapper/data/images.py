"""Reading camera images from disk with errors that name the file.

Rules: JPEG and PNG files must be complete (a JPEG ends with its end-of-image marker, a PNG with its
IEND chunk): a truncated file is an error, not an image with a grey lower half, which is what the
decoders return for it. Grayscale images are read as RGB with the grey value in all three channels;
an alpha channel is dropped.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from bimapper.errors import DatasetError

__all__ = ["check_complete", "read_rgb"]

_JPEG_START, _JPEG_END = b"\xff\xd8", b"\xff\xd9"
_PNG_START, _PNG_END = b"\x89PNG\r\n\x1a\n", b"IEND\xaeB`\x82"


def check_complete(data: bytes) -> str | None:
    """None when ``data`` is a complete JPEG or PNG (or another format, not checked), else the problem."""
    if data.startswith(_JPEG_START) and _JPEG_END not in data.rstrip(b"\x00")[-32:]:
        return "is a truncated JPEG (no end-of-image marker)"
    if data.startswith(_PNG_START) and not data.rstrip(b"\x00").endswith(_PNG_END):
        return "is a truncated PNG (no IEND chunk)"
    return None


def read_rgb(path: Path, what: str = "image", advice: str = "") -> np.ndarray:
    """``(H, W, 3)`` uint8 RGB of ``path``; a missing, truncated or undecodable file is a ``DatasetError``
    naming it (``what`` says which kind of image, e.g. "nuScenes image"; ``advice`` how to repair it)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise DatasetError(f"{what} {path} is missing{advice}") from None
    except OSError as exc:
        raise DatasetError(f"{what} {path} cannot be read ({exc.strerror}){advice}") from None
    problem = "is empty (0 bytes)" if not data else check_complete(data)
    bgr = None
    if not problem:
        try:
            bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        except cv2.error:  # OpenCV asserts on some malformed headers instead of returning None
            bgr = None
    if bgr is None:
        raise DatasetError(f"{what} {path} {problem or 'is not a readable image (corrupt?)'}{advice}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
