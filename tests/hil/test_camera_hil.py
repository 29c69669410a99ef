"""Camera drivers against real sources: a video file written here, and GenICam's simulated
producer (the ``viky.cti`` that ships in the ``genicam`` wheel).

Each frame of the test video carries its index in the green channel, so order,
end-of-file reopen and "newest frame wins" can be read off the pixels.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import cv2
import numpy as np
import pytest
from support import wait_until

from drivers.camera.grabber import CameraOpenError
from drivers.camera.opencv_camera import OpenCvCamera
from hal.registry import build_device
from hal.settings import CameraSettings
from hal.types import ColorOrder, Frame
from rover_fw.config.schema import RoverConfig

FRAMES = 6
STEP = 40  # green level per frame index; MJPG keeps it within a few levels


def _index(frame: Frame) -> int:
    green = float(frame.rgb()[:, :, 1].mean())
    return round(green / STEP)


@pytest.fixture
def video(tmp_path: Path) -> Path:
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 15, (64, 48))
    assert writer.isOpened(), "this OpenCV cannot write MJPG"
    for i in range(FRAMES):
        bgr = np.zeros((48, 64, 3), np.uint8)
        bgr[:, :, 2] = 200  # red in BGR order
        bgr[:, :, 1] = i * STEP
        writer.write(bgr)
    writer.release()
    return path


def _camera(path: Path, **settings: object) -> OpenCvCamera:
    base = {"fps": 60.0, "reopen_after_s": 0.5, "reopen_after_failures": 3}
    return OpenCvCamera(str(path), "file", CameraSettings(**(base | settings)))  # type: ignore[arg-type]


def test_video_frames_arrive_in_order_with_stamps_and_rgb(video: Path) -> None:
    cam = _camera(video)
    try:
        frames = [cam.read(timeout=2.0) for _ in range(FRAMES)]
    finally:
        cam.close()
    assert all(f is not None for f in frames)
    got = [f for f in frames if f is not None]
    assert [f.seq for f in got] == sorted({f.seq for f in got})  # each frame once, in order
    assert all(b.stamp > a.stamp for a, b in itertools.pairwise(got))
    first = got[0]
    assert first.color_order is ColorOrder.RGB and first.image.shape == (48, 64, 3)
    r, _g, b = (float(v) for v in first.image.reshape(-1, 3).mean(axis=0))
    assert r > 150 and b < 30  # the red written as BGR arrives as RGB red


def test_bgr_order_when_configured(video: Path) -> None:
    cam = _camera(video, color_order="bgr")
    try:
        frame = cam.read(timeout=2.0)
    finally:
        cam.close()
    assert frame is not None and frame.color_order is ColorOrder.BGR
    assert float(frame.image[:, :, 2].mean()) > 150  # red is the last channel in BGR


def test_end_of_file_reopens_and_the_video_starts_again(video: Path) -> None:
    cam = _camera(video)
    indices: list[int] = []
    try:

        def wrapped() -> bool:
            frame = cam.read(timeout=0.5)
            if frame is not None:
                indices.append(_index(frame))
            return len(indices) > FRAMES and indices[-1] < indices[-2]

        wait_until(wrapped, what="the video to loop back to its first frame")
        snap = cam.health.snapshot()
    finally:
        cam.close()
    assert snap["reopens"] >= 1 and snap["read_failures"] >= 3
    assert indices[0] == 0 and indices[-1] == 0  # from the first frame, and again
    assert indices == [*sorted(indices[:-1]), 0]  # in file order up to the restart


def test_the_newest_frame_wins(video: Path) -> None:
    cam = _camera(video)
    try:
        first = cam.read(timeout=2.0)
        assert first is not None
        # let the grabber produce several frames nobody reads
        wait_until(lambda: cam.frames_grabbed() >= first.seq + 3, what="three more frames grabbed")
        newest = cam.read(timeout=2.0)
        assert newest is not None
        assert newest.seq >= first.seq + 3  # the stale ones were overwritten, not queued
        again = cam.read(timeout=0.0)
        assert again is None or again.seq > newest.seq  # never the same frame twice
    finally:
        cam.close()


def test_a_lost_source_is_reopened_once_it_is_back(video: Path, tmp_path: Path) -> None:
    cam = _camera(video)
    try:
        assert cam.read(timeout=2.0) is not None
        hidden = tmp_path / "away.avi"
        video.rename(hidden)  # the camera goes away: reads fail at the end, reopen fails
        wait_until(
            lambda: cam.health.snapshot().get("open_failures", 0) >= 1,
            what="an open failure counted",
        )
        assert "does not exist" in str(cam.health.last_error)
        hidden.rename(video)  # and comes back
        wait_until(
            lambda: cam.read(timeout=0.2) is not None, what="a frame once the device is back"
        )
        assert cam.health.snapshot()["reopens"] >= 1
    finally:
        cam.close()


def test_open_errors_name_the_source(tmp_path: Path) -> None:
    with pytest.raises(CameraOpenError, match="does not exist"):
        OpenCvCamera(str(tmp_path / "missing.avi"), "file")
    if not cv2.videoio_registry.hasBackend(cv2.CAP_GSTREAMER):
        with pytest.raises(CameraOpenError, match="no GStreamer backend"):
            OpenCvCamera("videotestsrc ! appsink", "gstreamer")


def test_registry_builds_the_opencv_camera(video: Path) -> None:
    cam = build_device("camera", f"opencv:{video}", config=RoverConfig())
    try:
        assert isinstance(cam, OpenCvCamera) and cam.api == "file"
        assert cam.read(timeout=2.0) is not None
    finally:
        cam.close()


# -- GenICam through harvesters -------------------------------------------------------------
def _viky() -> str:
    import genicam

    cti = Path(genicam.__file__).with_name("viky.cti")
    if not cti.is_file():
        pytest.skip(f"the genicam wheel ships no simulated producer at {cti}")
    try:
        from harvesters.core import Harvester

        h = Harvester()
        h.add_file(str(cti), check_validity=True)
        h.update()
        found = len(h.device_info_list)
        h.reset()
    except Exception as exc:  # the GenTL runtime cannot load on this machine
        pytest.skip(f"simulated GenTL producer {cti} does not load here: {exc}")
    if not found:
        pytest.skip(f"simulated GenTL producer {cti} lists no camera")
    return str(cti)


def test_genicam_frames_from_the_simulated_producer() -> None:
    from drivers.camera.genicam_camera import GenicamCamera

    settings = CameraSettings(width=320, height=240, fps=30.0)
    cam = GenicamCamera(_viky(), serial="1", settings=settings)
    try:
        frames = [cam.read(timeout=3.0) for _ in range(3)]
    finally:
        cam.close()
    assert all(f is not None for f in frames)
    got = [f for f in frames if f is not None]
    assert all(f.image.shape == (240, 320, 3) for f in got)  # the size we asked for
    assert all(f.color_order is ColorOrder.RGB for f in got)
    assert got[0].seq < got[1].seq < got[2].seq
    assert got[0].stamp < got[1].stamp < got[2].stamp


def test_genicam_stream_loss_is_reopened() -> None:
    from drivers.camera.genicam_camera import GenicamCamera

    cam = GenicamCamera(_viky(), settings=CameraSettings(reopen_after_s=0.5))
    try:
        assert cam.read(timeout=3.0) is not None
        cam._acquirer.stop()  # fault: the stream stops (cable pulled, camera reset)
        wait_until(lambda: cam.health.snapshot().get("reopens", 0) >= 1, what="a reopen counted")
        last = cam.frames_grabbed()
        wait_until(lambda: cam.frames_grabbed() > last, what="frames again after the reopen")
    finally:
        cam.close()


def test_genicam_unknown_serial_is_a_clear_error() -> None:
    from drivers.camera.genicam_camera import GenicamCamera

    with pytest.raises(CameraOpenError, match="no camera with serial 999"):
        GenicamCamera(_viky(), serial="999")


def test_genicam_device_string_through_the_registry() -> None:
    cti = _viky()
    cam = build_device("camera", f"genicam:{cti}?serial=2", config=RoverConfig())
    try:
        assert cam.read(timeout=3.0) is not None
    finally:
        cam.close()
