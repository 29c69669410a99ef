"""The per-frame and per-tick hot paths outside the encoder, without torch or a model.

Slicer (frame -> 6 tiles), the navigability and target middlewares (random unit
prompt embeddings of the shipped databases' sizes), familiarity lookup against 10,000
remembered places, the motion mixer and one supervisor tick (LiDAR corridor check,
watchdogs, ESC send). Run with ``rover-fw bench hotpaths`` (or ``make bench``); never
part of the normal suite, never a timed assertion: each test checks only its output.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from support import FakeEsc, FakeFc, FakeLidar, ManualClock, perception

from hal.perception import Embedded
from hal.settings import Geometry
from hal.tiles import Slicer
from hal.types import Frame, MotionCommand, Pose
from rover_fw.config import RoverConfig
from rover_fw.middleware.contrast import ContrastMiddleware
from rover_fw.middleware.familiarity import FamiliarityMiddleware, FamiliaritySettings
from rover_fw.middleware.prompts import load_database, target_database
from rover_fw.perception.encoders.probe import camera_frame
from rover_fw.runtime.supervisor import Supervisor
from statemachine.mixer import MotionMixer
from statemachine.settings import Mixer

pytestmark = pytest.mark.bench

DIM = 512


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, DIM)).astype(np.float32)
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def embedded() -> Embedded:
    rng = np.random.default_rng(0)
    return Embedded(_unit(rng, 6), np.full(6, 30.0, np.float32), 2, 3, stamp=1.0)


def test_slicer_640x480_to_6_tiles(benchmark) -> None:
    frame = Frame(camera_frame(0), stamp=0.0)
    tiles = benchmark(Slicer().slice, frame)
    assert tiles.batch.shape == (6, 3, 224, 224)


@pytest.mark.parametrize("which", ["navigability", "target"])
def test_contrast_middleware(benchmark, embedded: Embedded, which: str) -> None:
    db = load_database("builtin:navigability") if which == "navigability" else None
    db = db or target_database("a brown teddy bear")
    rng = np.random.default_rng(1)
    mw = ContrastMiddleware(db, _unit(rng, len(db.positive)), _unit(rng, len(db.negative)))
    benchmark.name = f"{which}_middleware ({len(db.positive)}+{len(db.negative)} prompts)"
    assert benchmark(mw.score, embedded).shape == (2, 3)


def test_familiarity_lookup_10k_places(benchmark, embedded: Embedded) -> None:
    rng = np.random.default_rng(2)
    settings = FamiliaritySettings(capacity=10_000, half_life_s=None, min_strength=0.0)
    mem = FamiliarityMiddleware(DIM, settings)
    for t in range(10_000 // 6 + 1):  # distinct places (random directions never match)
        mem.score(Embedded(_unit(rng, 6), np.full(6, 30.0, np.float32), 2, 3, float(t)))
    assert mem.size == 10_000
    now = itertools.count(10**5)

    def step() -> np.ndarray:
        return mem.score(Embedded(embedded.embeddings, embedded.std, 2, 3, float(next(now))))

    assert benchmark(step).shape == (2, 3)


def test_mixer(benchmark) -> None:
    mixer = MotionMixer(Mixer(), Geometry(), cruise_speed=1.0)
    frame = perception(nav=[[0.2, 0.6, 0.4], [0.1, 0.5, 0.3]], fam=0.2)
    command = benchmark(mixer.mix, frame, 0.0)
    assert command.vx > 0


def test_supervisor_tick(benchmark) -> None:
    clock = ManualClock(100.0)
    esc = FakeEsc(clock)
    sup = Supervisor(
        RoverConfig(),
        esc,
        clock,
        lidar=FakeLidar(clock),
        fc=FakeFc(clock),
        odometry=lambda: Pose(stamp=clock.t),
    )

    def tick() -> None:
        clock.t += 0.02
        sup.submit(MotionCommand(vx=0.3))
        sup.tick()
        esc.sent.clear()  # the fake keeps every command; a real bus does not

    benchmark(tick)
    assert not sup.halted or sup.reasons
