"""Renders compared value for value (segmentation, depth, colour), view by view."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sim_hal.world.engine import CameraImage


def assert_same_renders(a: Sequence[CameraImage], b: Sequence[CameraImage]) -> None:
    for k, (x, y) in enumerate(zip(a, b, strict=True)):
        assert np.array_equal(x.seg, y.seg), f"view {k}: segmentation differs"
        assert np.array_equal(x.depth, y.depth), f"view {k}: depth differs"
        assert np.array_equal(x.rgb, y.rgb), f"view {k}: colour differs"
