"""GenICam pixel formats to images: channel order, Bayer tiles, size mismatches."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.camera.pixels import PixelFormatError, to_image
from hal.types import ColorOrder


@pytest.mark.parametrize(
    ("fmt", "top_left"),
    [("BayerRG8", (0, 0)), ("BayerGB8", (1, 0)), ("BayerGR8", (0, 1)), ("BayerBG8", (1, 1))],
)
def test_a_red_only_mosaic_demosaics_to_red(fmt: str, top_left: tuple[int, int]) -> None:
    raw = np.zeros((8, 8), np.uint8)
    raw[top_left[0] :: 2, top_left[1] :: 2] = 255  # the red sites of that tile
    image, order = to_image(raw.reshape(-1), 8, 8, fmt)
    assert order is ColorOrder.RGB
    assert tuple(image[4, 4]) == (255, 0, 0)


def test_packed_formats_keep_their_order_and_drop_alpha() -> None:
    rgba = np.tile(np.array([10, 20, 30, 255], np.uint8), 6)
    image, order = to_image(rgba, 3, 2, "RGBa8")
    assert image.shape == (2, 3, 3) and order is ColorOrder.RGB
    assert tuple(image[1, 2]) == (10, 20, 30)
    image, order = to_image(np.tile(np.array([1, 2, 3], np.uint8), 6), 3, 2, "BGR8")
    assert order is ColorOrder.BGR and tuple(image[0, 0]) == (1, 2, 3)


def test_the_image_is_a_copy_of_the_producer_buffer() -> None:
    buffer = np.full(2 * 2 * 3, 7, np.uint8)
    image, _ = to_image(buffer, 2, 2, "RGB8")
    buffer[:] = 0  # the producer reuses its buffer
    assert int(image.sum()) == 7 * 12


def test_mono_becomes_three_equal_channels() -> None:
    image, _ = to_image(np.arange(4, dtype=np.uint8), 2, 2, "Mono8")
    assert image.shape == (2, 2, 3) and tuple(image[1, 1]) == (3, 3, 3)


def test_unknown_format_and_wrong_size_are_clear_errors() -> None:
    with pytest.raises(PixelFormatError, match="'YUV422_8' is not supported"):
        to_image(np.zeros(8, np.uint8), 2, 2, "YUV422_8")
    with pytest.raises(PixelFormatError, match="does not hold 2x2x3"):
        to_image(np.zeros(5, np.uint8), 2, 2, "RGB8")
