"""The render worker draws what the world would draw in process, and never costs a frame."""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import socket
import threading

import numpy as np
import pytest

from rover_fw.cli.bench_table import BUNDLED_MAP
from sim_hal.settings import SimSettings
from sim_hal.world import World
from sim_hal.world.engine import CameraImage
from sim_hal.world.render_worker import RenderRequest, RenderWorker, WorkerRender
from tests.measure.wall_sides import random_views
from tests.support.renders import assert_same_renders

SIZE = (96, 72)


def world(worker: bool) -> World:
    """The bundled map, culled (its 885 wall boxes are under the default threshold)."""
    config = SimSettings(sim={"render_worker": worker, "cull_min_wall_boxes": 0})
    return World.from_map(BUNDLED_MAP, config, backend="tiny")


def assert_same(a: CameraImage, b: CameraImage) -> None:
    assert_same_renders([a], [b])


def renders(w: World, poses: list[tuple[float, float, float]]) -> list[CameraImage]:
    """One render from the robot's camera at each pose, all sent before any is waited for."""
    pending = []
    for x, y, yaw in poses:
        w.set_robot_pose(x, y, yaw)
        pending.append(w.render_async(*SIZE))
    return [p.result() for p in pending]


def test_the_worker_draws_what_the_world_draws_in_process() -> None:
    with world(False) as here:
        poses = random_views(here, 12, 3)
        reference = renders(here, poses)
        assert here._worker is None and here._culler is not None
    with world(True) as there:
        images = renders(there, poses)
        assert there._worker is not None and there._worker.failed is None
        assert there._culler is None  # the chunks are the child's alone
    assert_same_renders(images, reference)


def test_the_workers_robot_body_follows_the_parents() -> None:
    # An eye above and behind the robot looks down at it: the cylinder (drawn from its
    # collision shape) must stand where the parent's robot is, not where it was at the fork.
    with world(True) as w, world(False) as here:
        x, y, yaw = random_views(here, 1, 4)[0]
        for each in (w, here):
            each.set_robot_pose(x, y, yaw)
            each.render(*SIZE)  # forks the worker with the robot at (x, y)
        w.set_robot_pose(x + 0.3, y, yaw)
        here.set_robot_pose(x + 0.3, y, yaw)
        eye, look = (x - 1.0, y, 1.5), (x + 0.3, y, 0.0)
        got = w.render(*SIZE, eye=eye, look_at=look)
        want = here.render(*SIZE, eye=eye, look_at=look)
        assert (got.seg == w.robot.id).any()
        assert_same(got, want)


def test_a_body_added_after_the_fork_is_drawn_by_a_new_worker() -> None:
    with world(True) as w:
        start = w.places["start"]
        w.render(*SIZE)
        first = w._worker
        assert first is not None
        before = w.render_async(*SIZE)  # taken before the bear is there, not yet waited for
        ahead = (start.x + 1.2 * np.cos(start.yaw or 0.0), start.y + 1.2 * np.sin(start.yaw or 0.0))
        target = w.place_target(ahead)
        image = w.render(*SIZE)
        assert w._worker is not first and first._conn is None  # the old one was stopped
        assert (image.seg == target.id).any()
        assert not (before.result().seg == target.id).any()  # drawn by the old one, as it was
        assert w._worker.failed is None and not w._worker_off


def kill_child(w: World) -> None:
    worker = w._worker
    assert worker is not None and worker._process is not None and worker._process.pid
    os.kill(worker._process.pid, signal.SIGKILL)
    worker._process.join(5.0)


def test_a_dead_worker_costs_no_frame(caplog: pytest.LogCaptureFixture) -> None:
    with world(True) as w, world(False) as here:
        poses = random_views(here, 3, 7)
        reference = renders(here, poses)
        w.set_robot_pose(*poses[0])
        assert_same(w.render(*SIZE), reference[0])
        kill_child(w)
        w.set_robot_pose(*poses[1])
        with caplog.at_level(logging.WARNING):  # found at the send or at the wait
            assert_same(w.render(*SIZE), reference[1])
        assert "drawing in process" in caplog.text
        w.set_robot_pose(*poses[2])
        assert_same(w.render(*SIZE), reference[2])  # in process from now on
        assert w._worker is None and w._worker_off


def test_a_render_that_fails_in_the_worker_is_drawn_in_process() -> None:
    def draw(request: RenderRequest) -> CameraImage:
        raise RuntimeError("no such body")

    drawn = CameraImage(np.zeros((2, 2, 3), np.uint8), np.zeros((2, 2), np.int32), np.ones((2, 2)))
    why: list[Exception] = []
    worker = RenderWorker(0)
    worker.fork(draw)
    view = RenderRequest(*SIZE, (0.0, 0.0, 0.3), (1.0, 0.0, 0.3), 1.0, 45.0, (0.0, 0.0))
    pending = WorkerRender(worker, worker.submit(view), view, lambda r, e: why.append(e) or drawn)
    assert pending.result() is drawn
    assert "RuntimeError: no such body" in str(why[0])
    assert worker.failed and worker._process is None  # stopped on the first failure


def test_closing_the_world_stops_the_worker() -> None:
    w = world(True)
    w.render(*SIZE)
    worker = w._worker
    assert worker is not None and worker._process is not None
    process = worker._process
    assert process.is_alive()
    w.close()
    assert not process.is_alive() and process.exitcode == 0


def test_the_worker_keeps_none_of_the_parents_sockets_open() -> None:
    ours, peer = socket.socketpair()
    try:
        with world(True) as w:
            w.render(*SIZE)  # the fork: the child got copies of both ends
            ours.close()
            peer.settimeout(5.0)
            assert peer.recv(1) == b""  # closed for the peer, the worker still running
            assert w._worker is not None and w._worker._process is not None
            assert w._worker._process.is_alive()
    finally:
        peer.close()


def test_two_threads_rendering_at_once_each_get_their_own_view() -> None:
    with world(False) as here:
        x, y, _ = random_views(here, 1, 8)[0]
        here.set_robot_pose(x, y, 0.0)
        views = [((x, y, 0.3), (x + 1.0, y, 0.3)), ((x, y, 0.3), (x - 1.0, y, 0.3))]
        reference = [here.render(*SIZE, eye=eye, look_at=look) for eye, look in views]
    with world(True) as w:
        w.set_robot_pose(x, y, 0.0)
        got: dict[int, list[CameraImage]] = {0: [], 1: []}

        def draw(k: int) -> None:
            eye, look = views[k]
            got[k] = [w.render(*SIZE, eye=eye, look_at=look) for _ in range(15)]

        threads = [threading.Thread(target=draw, args=(k,)) for k in (0, 1)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60.0)
        assert w._worker is not None and w._worker.failed is None
    for k in (0, 1):
        assert len(got[k]) == 15
        for image in got[k]:
            assert_same(image, reference[k])


def _render_in_a_pool_worker(_: int) -> tuple[bool, bool]:
    with world(True) as w:
        image = w.render(*SIZE)
        return bool((image.seg >= 0).any()), w._worker_off


def test_a_daemonic_process_draws_in_process() -> None:
    with multiprocessing.get_context("fork").Pool(1) as pool:  # its workers are daemonic
        drawn, off = pool.map(_render_in_a_pool_worker, [0])[0]
    assert drawn and off
