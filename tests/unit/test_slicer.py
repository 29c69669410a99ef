"""Slicer: grid geometry, colour order, normalisation equal to open_clip's, no frame copy."""

from __future__ import annotations

import tracemalloc

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.tiles import (
    InputSpec,
    Slicer,
    SlicerError,
    resize_plan,
    tile_boxes,
    tile_std,
)
from hal.types import ColorOrder, Frame


def scene(h: int, w: int, seed: int = 1) -> np.ndarray:
    """A smooth camera-like image: low-frequency pattern plus blurred noise."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    img = np.stack([120 + 80 * np.sin(xx / 37.0 + c) * np.cos(yy / 53.0 - c) for c in range(3)], -1)
    noise = cv2.GaussianBlur(rng.normal(0, 40, (h, w, 3)).astype(np.float32), (0, 0), 3)
    return np.clip(img + noise, 0, 255).astype(np.uint8)


def test_default_grid_is_two_rows_three_columns_with_twenty_percent_overlap() -> None:
    boxes = tile_boxes(480, 640, 2, 3, 0.2)
    assert boxes.shape == (6, 4)
    (y0, y1, x0, x1), (_, _, nx0, _) = boxes[0], boxes[1]
    width = x1 - x0
    assert (x1 - nx0) / width == pytest.approx(0.2, abs=0.01)  # shared width = 20% of a tile
    # vertical neighbours (near row 0 vs far row 1) share 20% of a tile's height
    fy0, fy1 = boxes[3][0], boxes[3][1]
    assert (fy1 - y0) / (y1 - y0) == pytest.approx(0.2, abs=0.01)
    # row 0 is the near band: the bottom of the image
    assert y1 == 480 and fy0 == 0
    # columns run left to right, the grid covers the frame exactly
    assert boxes[0][2] == 0 and boxes[2][3] == 640


@settings(max_examples=60, deadline=None)
@given(
    h=st.integers(16, 2000),
    w=st.integers(16, 3000),
    rows=st.integers(1, 4),
    cols=st.integers(1, 5),
    overlap=st.floats(0.0, 0.5),
)
def test_any_frame_size_is_covered_with_the_requested_overlap(h, w, rows, cols, overlap) -> None:
    boxes = tile_boxes(h, w, rows, cols, overlap)
    assert len(boxes) == rows * cols
    assert boxes[:, 0].min() == 0 and boxes[:, 1].max() == h
    assert boxes[:, 2].min() == 0 and boxes[:, 3].max() == w
    widths = boxes[:cols, 3] - boxes[:cols, 2]
    if cols > 1 and widths.min() >= 20:
        shared = boxes[: cols - 1, 3] - boxes[1:cols, 2]
        assert np.all(np.abs(shared / widths[:-1] - overlap) <= 2.0 / widths[:-1] + 1e-9)


def test_too_small_frame_and_bad_grid_are_errors() -> None:
    with pytest.raises(SlicerError, match="too small"):
        tile_boxes(3, 3, 2, 3, 0.2)
    with pytest.raises(SlicerError, match="overlap"):
        Slicer(overlap=0.95)
    with pytest.raises(SlicerError, match="grid"):
        Slicer(rows=0)
    with pytest.raises(SlicerError, match="uint8"):
        Slicer().resize_tiles(np.zeros((10, 10, 3), np.float32))


def test_batch_shape_dtype_and_tile_order() -> None:
    img = np.zeros((480, 640, 3), np.uint8)
    img[240:, :213] = 255  # near-left tile bright, everything else black
    tiles = Slicer().slice(Frame(img, stamp=3.5, seq=7))
    assert tiles.batch.shape == (6, 3, 224, 224) and tiles.batch.dtype == np.float32
    assert tiles.batch.flags.c_contiguous
    assert tiles.stamp == 3.5 and tiles.seq == 7 and (tiles.rows, tiles.cols) == (2, 3)
    means = tiles.batch.mean(axis=(1, 2, 3))
    assert means.argmax() == 0  # row 0 = near (bottom), col 0 = left


@pytest.mark.parametrize(
    "shape", [(480, 640), (720, 1280), (120, 160), (1080, 1920), (600, 400), (2160, 3840)]
)
def test_preprocessing_equals_open_clip_transform(shape: tuple[int, int]) -> None:
    pil = pytest.importorskip("PIL.Image")
    transform = pytest.importorskip("open_clip.transform").image_transform(224, is_train=False)
    img = scene(*shape)
    slicer = Slicer()
    ours = slicer.slice(Frame(img, 0.0)).batch
    ref = np.stack(
        [
            transform(pil.fromarray(img[y0:y1, x0:x1])).numpy()
            for y0, y1, x0, x1 in tile_boxes(*shape, 2, 3, 0.2)
        ]
    )
    diff = np.abs(ours - ref)  # normalised units: 1 grey level is about 0.015
    assert diff.mean() < 0.01
    assert np.quantile(diff, 0.99) < 0.035
    cos = (ours * ref).sum(axis=(1, 2, 3)) / (
        np.linalg.norm(ours.reshape(6, -1), axis=1) * np.linalg.norm(ref.reshape(6, -1), axis=1)
    )
    assert cos.min() > 0.9999


def test_squash_mode_keeps_the_whole_tile() -> None:
    plans = Slicer(spec=InputSpec(resize_mode="squash")).plan(480, 640)
    assert [p[:4] for p in plans] == [tuple(b) for b in tile_boxes(480, 640, 2, 3, 0.2).tolist()]
    assert all(p[4:] == (224, 224, 0, 0) for p in plans)


def test_shortest_rule_matches_torchvision_resize_then_centre_crop() -> None:
    # 246 wide x 267 high: width is the short side -> 224 x int(224 * 267 / 246) = 243
    assert resize_plan(267, 246, (224, 224)) == (243, 224, 10, 0)
    assert resize_plan(100, 200, (50, 50)) == (50, 100, 0, 25)
    assert resize_plan(64, 64, (224, 224)) == (224, 224, 0, 0)


def test_bgr_frames_give_the_same_batch_as_rgb() -> None:
    img = scene(480, 640)
    slicer = Slicer()
    rgb = slicer.slice(Frame(img, 0.0, ColorOrder.RGB))
    bgr = slicer.slice(Frame(np.ascontiguousarray(img[:, :, ::-1]), 0.0, ColorOrder.BGR))
    np.testing.assert_array_equal(rgb.batch, bgr.batch)
    np.testing.assert_allclose(rgb.std, bgr.std, rtol=1e-5)


def test_normalisation_matches_the_formula() -> None:
    spec = InputSpec(size=(32, 48), mean=(0.1, 0.2, 0.3), std=(0.5, 0.25, 0.125))
    img = np.full((64, 96, 3), (51, 102, 204), np.uint8)
    batch = Slicer(1, 1, 0.0, spec).slice(Frame(img, 0.0)).batch
    assert batch.shape == (1, 3, 32, 48)
    expected = [(51 / 255 - 0.1) / 0.5, (102 / 255 - 0.2) / 0.25, (204 / 255 - 0.3) / 0.125]
    np.testing.assert_allclose(batch[0].mean(axis=(1, 2)), expected, rtol=1e-5)


def test_tile_std_flags_feature_poor_tiles() -> None:
    img = scene(480, 640)
    img[200:, :260] = 128  # a blank wall over the whole near-left tile
    tiles = Slicer().slice(Frame(img, 0.0))
    assert tiles.std[0] == pytest.approx(0.0, abs=1e-3)
    assert tiles.std[1:].min() > 10
    raw = Slicer().resize_tiles(img)
    np.testing.assert_allclose(tile_std(raw), raw.reshape(6, -1).std(axis=1), rtol=1e-4, atol=1e-3)


def test_slicing_a_large_frame_never_copies_it() -> None:
    img = scene(2160, 3840)  # 24.9 MB
    slicer = Slicer()
    slicer.slice(Frame(img, 0.0))  # warm the geometry cache
    frame = Frame(np.ascontiguousarray(img[:, :, ::-1]), 0.0, ColorOrder.BGR)
    tracemalloc.start()
    tiles = slicer.slice(frame)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    outputs = tiles.batch.nbytes + 6 * 224 * 224 * 3  # the batch and the uint8 staging tiles
    assert peak < outputs + 1_000_000 < img.nbytes
