"""GenICam pixel formats (PFNC names) -> H x W x 3 uint8 images with their channel order."""

from __future__ import annotations

import cv2
import numpy as np

from hal.types import ColorOrder

# OpenCV's explicit Bayer names give the 2x2 tile from the top-left pixel, as PFNC does.
_BAYER = {
    "BayerRG8": cv2.COLOR_BayerRGGB2RGB,
    "BayerGB8": cv2.COLOR_BayerGBRG2RGB,
    "BayerGR8": cv2.COLOR_BayerGRBG2RGB,
    "BayerBG8": cv2.COLOR_BayerBGGR2RGB,
}
_PACKED = {
    "RGB8": (3, ColorOrder.RGB),
    "RGB8Packed": (3, ColorOrder.RGB),
    "BGR8": (3, ColorOrder.BGR),
    "BGR8Packed": (3, ColorOrder.BGR),
    "RGBa8": (4, ColorOrder.RGB),
    "RGBA8": (4, ColorOrder.RGB),
    "BGRa8": (4, ColorOrder.BGR),
    "BGRA8": (4, ColorOrder.BGR),
}
SUPPORTED = ("Mono8", *_PACKED, *_BAYER)


class PixelFormatError(ValueError):
    """A buffer in a format we cannot convert, or whose size does not match its format."""


def to_image(data: np.ndarray, width: int, height: int, fmt: str) -> tuple[np.ndarray, ColorOrder]:
    """A contiguous copy of the buffer as H x W x 3 and the order of its channels."""
    flat = np.asarray(data, dtype=np.uint8).reshape(-1)
    channels = _PACKED[fmt][0] if fmt in _PACKED else 1
    if fmt not in SUPPORTED:
        raise PixelFormatError(f"pixel format {fmt!r} is not supported; use one of {SUPPORTED}")
    if flat.size != width * height * channels:
        raise PixelFormatError(
            f"{fmt} buffer of {flat.size} bytes does not hold {width}x{height}x{channels}"
        )
    if fmt == "Mono8":
        return cv2.cvtColor(flat.reshape(height, width), cv2.COLOR_GRAY2RGB), ColorOrder.RGB
    if fmt in _BAYER:
        return cv2.cvtColor(flat.reshape(height, width), _BAYER[fmt]), ColorOrder.RGB
    order = _PACKED[fmt][1]
    # A copy: the producer reuses the buffer as soon as it is queued again.
    return np.array(flat.reshape(height, width, channels)[:, :, :3], copy=True), order
