"""The sim camera: frames at the configured rate in simulated time, freeze faults, registry."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from hal.devicestring import DeviceStringError
from hal.registry import build_device
from hal.types import ColorOrder
from rover_fw.config import load_config_text
from sim_hal.camera import SimCamera
from sim_hal.clock import SimClock
from sim_hal.settings import SimSettings
from sim_hal.world import World
from sim_hal.world.loop import SimLoop


@pytest.fixture(scope="module")
def world() -> Iterator[World]:
    """A frame is published when taken (the latency has its own test below)."""
    at_once = SimSettings(sim={"camera_latency_s": 0.0})
    with World.open_floor((8.0, 8.0), at_once, backend="tiny") as w:
        w.set_robot_pose(-2.0, 0.0, 0.0)
        w.place_target((0.0, 0.0))
        yield w


def test_loop_renders_at_the_camera_rate_with_sim_stamps(world: World) -> None:
    clock = SimClock(start=world.time)
    t0 = clock.now()
    loop = SimLoop(world, clock, time_step_s=0.01)
    camera = SimCamera(world, clock, width=48, height=32, rate_hz=5.0)
    loop.add_hook(camera.tick)
    loop.run_for(1.0)
    # due from t0 every 0.2 s: the steps at t0 + 0.01, 0.2, 0.4, 0.6, 0.8, 1.0 render
    assert camera.health.snapshot()["frames"] == 6
    frame = camera.read(timeout=0.0)
    assert frame is not None and frame.seq == 6
    assert frame.image.shape == (32, 48, 3) and frame.color_order is ColorOrder.RGB
    assert frame.stamp == pytest.approx(t0 + 1.0, abs=1e-6)
    assert camera.read(timeout=0.05) is None  # newest already returned, none new
    view = camera.view(frame.seq)
    assert view is not None and view.image.seg.shape == (32, 48)
    assert camera.view(1) is not None and camera.view(99) is None


def test_without_a_loop_read_renders_and_advances_a_free_clock(world: World) -> None:
    clock = SimClock(start=100.0)
    camera = SimCamera(world, clock, width=32, height=24, rate_hz=10.0)
    first = camera.read()
    second = camera.read()
    assert first is not None and second is not None
    assert (first.seq, second.seq) == (1, 2)
    assert second.stamp - first.stamp == pytest.approx(0.1)
    assert clock.now() == pytest.approx(100.1)


def test_freeze_repeat_and_stop(world: World) -> None:
    clock = SimClock()
    camera = SimCamera(world, clock, width=32, height=24, rate_hz=10.0)
    live = camera.read()
    assert live is not None
    camera.freeze("repeat")
    world.step(0.1, yaw_rate=3.0)  # the view changes, the frozen image does not
    stale = camera.read()
    assert stale is not None and stale.seq > live.seq and stale.stamp > live.stamp
    assert np.array_equal(stale.image, live.image)
    camera.freeze("stop")
    assert camera.read(timeout=0.05) is None
    camera.freeze(None)
    fresh = camera.read()
    assert fresh is not None and not np.array_equal(fresh.image, live.image)
    with pytest.raises(ValueError, match="freeze mode"):
        camera.freeze("blur")  # type: ignore[arg-type]
    counters = camera.health.snapshot()
    assert counters["freeze_repeat"] == counters["freeze_stop"] == 1
    world.step(0.1, yaw_rate=-3.0)


def test_registry_builds_the_sim_camera_on_the_loop(world: World) -> None:
    clock = SimClock(start=world.time)
    loop = SimLoop(world, clock, time_step_s=0.01)
    camera = build_device(
        "camera", "sim:front?width=40&height=30&fov=60&rate=20", world=world, clock=clock, loop=loop
    )
    assert isinstance(camera, SimCamera)
    assert (camera.width, camera.height, camera.hfov_deg, camera.rate_hz) == (40, 30, 60.0, 20.0)
    loop.run_for(0.1)
    assert camera.read(timeout=0.0) is not None and camera.health.snapshot()["frames"] == 3
    camera.close()
    assert camera.read(timeout=0.0) is None
    with pytest.raises(DeviceStringError, match="renders a World"):
        build_device("camera", "sim:front")
    with pytest.raises(DeviceStringError, match="numbers"):
        build_device("camera", "sim:front?fov=wide", world=world)


def test_bgr_order_from_config_flips_channels() -> None:
    config = load_config_text("camera:\n  color_order: bgr\n")
    with World.open_floor((6.0, 6.0), config, backend="tiny") as w:
        w.set_robot_pose(-1.0, 0.0, 0.0)
        w.place_target((0.0, 0.0))
        camera = build_device("camera", "sim:front?width=64&height=48", world=w, clock=SimClock())
        frame = camera.read()
        assert frame is not None and frame.color_order is ColorOrder.BGR
        view = camera.view(frame.seq)
        assert view is not None
        assert np.array_equal(frame.rgb(), view.image.rgb)


def test_bad_optics_are_rejected(world: World) -> None:
    with pytest.raises(ValueError, match="bad optics"):
        SimCamera(world, SimClock(), width=4, height=4)


def latency_run(latency_s: float, worker: bool) -> tuple[list[tuple[float, float]], list]:
    """A turning robot's camera at 5 Hz for 1 s on a loop: (stamp, publish time) of each
    frame read after every step, and the images."""
    config = SimSettings(sim={"camera_latency_s": latency_s, "render_worker": worker})
    with World.open_floor((8.0, 8.0), config, backend="tiny") as w:
        w.set_robot_pose(-2.0, 0.0, 0.0)
        w.place_target((0.0, 0.0))
        t0 = w.time
        clock = SimClock(start=t0)
        loop = SimLoop(w, clock, time_step_s=0.01, velocity=lambda: (0.0, 0.0, 1.0))
        camera = build_device(
            "camera", "sim:front?width=48&height=32&rate=5", world=w, clock=clock, loop=loop
        )
        assert loop.hooks[0] == camera.begin and loop.hooks[-1] == camera.tick
        times, images = [], []
        for _ in range(100):
            now = loop.step()
            frame = camera.read(timeout=0.0)
            if frame is not None:
                times.append((frame.stamp - t0, now - t0))
                images.append(frame.image)
        return times, images


def test_a_camera_latency_delays_each_frame_and_keeps_its_stamp() -> None:
    at_once, now_images = latency_run(0.0, worker=True)
    late, late_images = latency_run(0.05, worker=True)
    assert [round(s, 2) for s, _ in at_once] == [0.01, 0.2, 0.4, 0.6, 0.8, 1.0]
    assert [round(s, 2) for s, _ in late] == [0.01, 0.2, 0.4, 0.6, 0.8]  # 1.0 not yet out
    assert all(p == pytest.approx(s) for s, p in at_once)
    assert all(p == pytest.approx(s + 0.05) for s, p in late)
    for a, b in zip(now_images, late_images, strict=False):  # the same views, later
        assert np.array_equal(a, b)
    in_process, images = latency_run(0.05, worker=False)
    assert in_process == late
    assert all(np.array_equal(a, b) for a, b in zip(images, late_images, strict=True))


def test_on_demand_a_free_clock_moves_on_to_each_frames_delivery() -> None:
    config = SimSettings(sim={"camera_latency_s": 0.05})
    with World.open_floor((6.0, 6.0), config, backend="tiny") as w:
        clock = SimClock(start=10.0)
        camera = SimCamera(w, clock, width=32, height=24, rate_hz=10.0)
        first, second = camera.read(), camera.read()
        assert first is not None and second is not None
        assert (first.stamp, second.stamp) == pytest.approx((10.0, 10.1))
        assert clock.now() == pytest.approx(10.15)  # the second frame's delivery
