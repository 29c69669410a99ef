"""The simulation's oracle as a pipeline perception source (simulation only, always labelled).

The oracle itself (:mod:`sim_hal.oracle`) reads tile scores and place descriptors off
the renderer; this wrapper gives it the pipeline's three stages and the application's
real familiarity middleware, so familiarity is scored and memorised exactly as with
CLIP. Only the ``sim`` command builds one (the application never imports the sim).
"""

from __future__ import annotations

from typing import Any, Protocol

from hal.perception import Perception, PlaceMemory
from rover_fw.config.schema import Familiarity
from rover_fw.middleware.familiarity import FamiliarityMiddleware, FamiliaritySettings


class Oracle(Protocol):
    """What :class:`sim_hal.oracle.Oracle` offers the pipeline."""

    def view_of(self, frame: Any) -> Any: ...
    def perceive(self, frame: Any, familiarity: PlaceMemory | None = None) -> Perception: ...


class OraclePerception:
    """Preprocess = the render behind the frame; inference = the renderer; correlation =
    the oracle's scores plus the real familiarity middleware on its place descriptors."""

    label = "oracle"

    def __init__(self, oracle: Oracle, descriptor_dim: int, familiarity: Familiarity) -> None:
        self.oracle = oracle
        self.familiarity = FamiliarityMiddleware(
            descriptor_dim, FamiliaritySettings.from_config(familiarity)
        )

    def preprocess(self, frame: Any) -> Any:
        return self.oracle.view_of(frame)

    def infer(self, view: Any) -> Any:
        return view  # the renderer already did the "inference": segmentation and depth

    def correlate(self, view: Any) -> Perception:
        return self.oracle.perceive(view, self.familiarity)

    def reset_mission(self) -> None:
        self.familiarity.reset()
