"""The documented views of the sim world, written as PNGs for docs/sim.md.

``python -m tests.measure.world_views --out docs/images`` renders, on the bundled AWS
small warehouse map, what the robot's camera sees in three situations (open
floor with the bear ahead, a wall close up, clutter), each as RGB | segmentation
| depth, plus a top view of the world with the robot, bear and props.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import cv2
import numpy as np

from hal.perception import Perception
from hal.tiles import tile_boxes
from rover_fw.cli.bench_table import BUNDLED_MAP
from sim_hal.camera import SimCamera
from sim_hal.clock import SimClock
from sim_hal.oracle import Oracle
from sim_hal.world.engine import CameraImage
from sim_hal.world.world import World

#: Segmentation colours (RGB) per body kind.
KIND_COLOURS = {
    "floor": (90, 160, 90),
    "wall": (150, 150, 170),
    "box": (220, 170, 60),
    "shelf": (170, 110, 60),
    "target": (220, 40, 40),
}
SKY = (255, 255, 255)


def segmentation_rgb(world: World, image: CameraImage) -> np.ndarray:
    out = np.empty(image.rgb.shape, dtype=np.uint8)
    out[:] = SKY
    for kind, mask in world.kind_image(image.seg).items():
        out[mask] = KIND_COLOURS[kind]
    return out


def depth_rgb(image: CameraImage, far: float = 10.0) -> np.ndarray:
    """Depth as a grey ramp, white near, black at ``far`` metres and beyond."""
    grey = (255.0 * (1.0 - np.clip(image.depth / far, 0.0, 1.0))).astype(np.uint8)
    return np.repeat(grey[:, :, None], 3, axis=2)


def panel(world: World, image: CameraImage, title: str) -> np.ndarray:
    """RGB | segmentation | depth side by side with a caption strip (RGB order)."""
    row = np.hstack([image.rgb, segmentation_rgb(world, image), depth_rgb(image)])
    strip = np.full((28, row.shape[1], 3), 255, dtype=np.uint8)
    cv2.putText(strip, title, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([strip, row])


def top_view(world: World, scale: int = 3) -> np.ndarray:
    """The wall grid seen from above with the props, the bear and the robot (RGB)."""
    blocked = world.grid.grid[::-1] != 0
    img = np.where(blocked[:, :, None], 60, 245).astype(np.uint8).repeat(3, axis=2)
    img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    h = img.shape[0]

    def px(x: float, y: float) -> tuple[int, int]:
        lx, ly = world.grid.world_to_local(x, y)
        return int(lx / world.grid.resolution * scale), int(h - ly / world.grid.resolution * scale)

    per_m = scale / world.grid.resolution
    for body in world.scene.bodies.values():
        if body.size is not None:  # a prop: its rotated footprint
            c, s = math.cos(body.yaw), math.sin(body.yaw)
            hx, hy = body.size[0] / 2, body.size[1] / 2
            corners = [
                px(body.x + c * u - s * v, body.y + s * u + c * v)
                for u, v in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))
            ]
            cv2.fillPoly(img, [np.array(corners, dtype=np.int32)], KIND_COLOURS[body.kind])
        elif body.kind == "target":
            r = max(2, int(body.radius * per_m))
            cv2.circle(img, px(body.x, body.y), r, KIND_COLOURS["target"], -1)
    pose = world.robot_pose()
    centre = px(pose.x, pose.y)
    cv2.circle(img, centre, int(world.robot.radius * per_m), (40, 90, 220), -1)
    tip = px(pose.x + 0.6 * math.cos(pose.yaw), pose.y + 0.6 * math.sin(pose.yaw))
    cv2.line(img, centre, tip, (0, 0, 0), 2)
    return img


def oracle_overlay(rgb: np.ndarray, perception: Perception, boxes: list) -> np.ndarray:
    """The frame with the oracle's tile grid and its navigability / target scores."""
    out = rgb.copy()
    rows, cols = perception.rows, perception.cols
    for i, (y0, y1, x0, x1) in enumerate(boxes):
        r, c = divmod(i, cols)
        colour = (40, 200, 40) if perception.navigability[r, c] > 0 else (220, 40, 40)
        cv2.rectangle(out, (int(x0) + 1, int(y0) + 1), (int(x1) - 2, int(y1) - 2), colour, 1)
        label = f"N{perception.navigability[r, c]:+.2f} T{perception.target[r, c]:+.2f}"
        y = int(y1) - 6 if r == 0 else int(y0) + 14
        cv2.putText(out, label, (int(x0) + 4, y), cv2.FONT_HERSHEY_SIMPLEX, 0.36, colour, 1)
    strip = np.full((28, out.shape[1], 3), 255, dtype=np.uint8)
    title = f"ORACLE perception (simulation only), {rows}x{cols} tiles"
    cv2.putText(strip, title, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([strip, out])


def render_views(out: Path, width: int = 320, height: int = 240) -> list[Path]:
    """Write sim_open_floor_bear.png, sim_wall_close.png, sim_clutter.png, sim_top_view.png
    and sim_oracle_tiles.png (the oracle's scores on the open-floor and clutter views)."""
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def save(name: str, rgb: np.ndarray) -> None:
        path = out / name
        cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        written.append(path)

    with World.from_map(BUNDLED_MAP) as world:
        backend = world.backend
        camera = SimCamera(world, SimClock(), width=width * 2, height=height * 2)
        oracle = Oracle(camera)

        def oracle_view() -> np.ndarray:
            frame = camera.capture()
            boxes = tile_boxes(frame.height, frame.width, oracle.rows, oracle.cols, oracle.overlap)
            return oracle_overlay(frame.rgb(), oracle.perceive(frame), boxes)

        start = world.places["start"]
        world.set_robot_pose(start.x, start.y, math.pi / 2)
        world.place_target((start.x, start.y + 3.0))
        save(
            "sim_open_floor_bear.png",
            panel(world, world.render(width, height), f"open floor, bear 3 m ahead ({backend})"),
        )
        open_scores = oracle_view()
        world.set_robot_pose(-5.0, -3.0, math.pi)
        while world.contact_count == 0 and world.time < 60.0:
            world.step(0.05, vx=0.5)  # drive west until the wall stops the robot
        save(
            "sim_wall_close.png",
            panel(world, world.render(width, height), f"the west wall, touching it ({backend})"),
        )
        world.set_robot_pose(start.x, start.y, math.pi / 2)
        world.place_target((start.x + 0.4, start.y + 4.5))
        world.scatter_props(14, around=(start.x, start.y + 3.0), radius=2.5)
        save(
            "sim_clutter.png",
            panel(world, world.render(width, height), f"clutter: boxes and shelves ({backend})"),
        )
        save("sim_top_view.png", top_view(world))
        save("sim_oracle_tiles.png", np.hstack([open_scores, oracle_view()]))
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/images"))
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    args = parser.parse_args(argv)
    for path in render_views(args.out, args.width, args.height):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
