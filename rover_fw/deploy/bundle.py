"""``make bundle``: the one tarball a rover needs, with no network on the rover.

Layout of ``dist/rover-fw-VERSION-ARCH.tar`` (one folder of the same name):

- ``wheels/`` and ``requirements.lock``: the pinned set for the target (wheelhouse);
- ``models/``: the files of the ONNX export the config loads (only those: one
  precision of the image tower, the fp32 text tower, tokenizer, metadata);
- ``prompt-cache/``: the text embeddings cached here for that export;
- ``config/rover.yaml``: the rover config, ``install.sh``, ``bundle.json`` (release id,
  target), ``SHA256SUMS``.

What it carries and why: the rover runs CLIP through ONNX Runtime on the exported
towers, so torch, open_clip and onnx (the clip extra, 1 GB+ of wheels, and on aarch64
another torch pair than here) stay on the laptop that exports. The tar is not
compressed: wheels and ONNX weights barely shrink (gzip -1 saved 1.3% of the aarch64
wheelhouse and took 10 s).
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import tarfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from packaging.utils import parse_wheel_filename

from rover_fw.config import ConfigError, RoverConfig, load_config
from rover_fw.deploy.install import BUNDLE_MANIFEST
from rover_fw.deploy.models import cached_prompts, missing_files, shipped_files, text_cache_id
from rover_fw.deploy.wheelhouse import Target, build_wheel, download, lock
from rover_fw.perception.encoders.base import EncoderError
from rover_fw.perception.encoders.ort_backend import read_metadata

INSTALL_SCRIPT = Path(__file__).resolve().parents[1] / "assets" / "deploy" / "install.sh"


class BundleError(RuntimeError):
    """The bundle cannot be built as asked; the message says what to change."""


@dataclass(frozen=True)
class BundleSpec:
    target: Target
    project: Path  # the source checkout (pyproject.toml, constraints.txt)
    out_dir: Path
    config: Path
    models: Path | None = None  # ONNX export; default: the config's pipeline.weights
    prompt_cache: Path | None = None  # default: the config's prompts.cache_dir
    extras: tuple[str, ...] = ()


@dataclass
class BundleResult:
    path: Path
    release: str
    wheels: int
    models: list[str]
    prompt_cache: list[str]
    seconds: float
    notes: list[str] = field(default_factory=list)

    @property
    def size(self) -> int:
        return self.path.stat().st_size


def _models(spec: BundleSpec, config: RoverConfig) -> tuple[Path | None, list[str], str | None]:
    """The export folder, the files of it to ship and its text-cache key (or nothing)."""
    pipe = config.pipeline
    if pipe.encoder == "torch" and "clip" not in spec.extras:
        raise BundleError(
            "pipeline.encoder is torch, and the bundle has no torch: export the model "
            "(rover-fw model export) and run it with ONNX Runtime, or add --extras clip"
        )
    folder = spec.models or (Path(pipe.weights).expanduser() if pipe.weights else None)
    if folder is None or pipe.encoder == "torch":
        return None, [], None
    try:
        meta = read_metadata(folder, pipe.model)
    except EncoderError as exc:
        raise BundleError(str(exc)) from None
    missing = missing_files(pipe, folder)
    if missing:
        raise BundleError(
            f"{folder}: missing {', '.join(missing)} for precision {pipe.precision} "
            "(re-export with rover-fw model export)"
        )
    return folder, list(shipped_files(pipe, folder)), text_cache_id(meta)


def _hash_tree(folder: Path) -> str:
    """``sha256sum`` lines of every file under ``folder`` (what install.sh checks)."""
    lines = []
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        with path.open("rb") as fh:
            digest = hashlib.file_digest(fh, "sha256").hexdigest()
        lines.append(f"{digest}  {path.relative_to(folder).as_posix()}")
    return "\n".join(lines) + "\n"


def _git_describe(project: Path) -> str | None:
    try:
        done = subprocess.run(
            ["git", "-C", str(project), "describe", "--always", "--dirty"],
            capture_output=True,
            text=True,
            check=False,
            timeout=30,
        )
    except OSError:
        return None
    return done.stdout.strip() or None


def build_bundle(spec: BundleSpec, echo: Callable[[str], None] = print) -> BundleResult:
    """Build the bundle of ``spec`` into ``spec.out_dir``; returns where and what."""
    t0 = time.monotonic()
    try:
        config = load_config(spec.config)
    except ConfigError as exc:
        raise BundleError(str(exc)) from None
    export, model_files, cache_id = _models(spec, config)
    notes = []
    if export is None:
        notes.append(
            "no ONNX export bundled: the rover has no perception until pipeline.weights "
            "points at one (make bundle MODELS=DIR)"
        )
    spec.out_dir.mkdir(parents=True, exist_ok=True)
    work = spec.out_dir / f".build-{spec.target.arch}"
    if work.exists():
        shutil.rmtree(work)
    work.mkdir()
    log = work / "pip.log"
    own = build_wheel(spec.project, work / "own", log)
    name, version, *_ = parse_wheel_filename(own.name)
    folder = work / f"{name}-{version}-{spec.target.arch}"
    (folder / "wheels").mkdir(parents=True)
    echo(f"resolving the pinned set for {spec.target.arch} (pip download, log {log}) ...")
    wheels = download(
        own,
        spec.extras,
        spec.target,
        constraints=spec.project / "constraints.txt",
        dest=folder / "wheels",
        log=log,
    )
    (folder / "requirements.lock").write_text(lock(wheels), encoding="utf-8")
    (folder / "config").mkdir()
    shutil.copyfile(spec.config, folder / "config" / "rover.yaml")
    if export is not None:
        (folder / "models").mkdir()
        for file in model_files:
            shutil.copyfile(export / file, folder / "models" / file)
    cache_dir = spec.prompt_cache or Path(config.prompts.cache_dir).expanduser()
    cached = [p for p, (key, _) in cached_prompts(cache_dir).items() if key == cache_id]
    if cached:
        (folder / "prompt-cache").mkdir()
        for path in cached:
            shutil.copyfile(path, folder / "prompt-cache" / path.name)
    shutil.copyfile(INSTALL_SCRIPT, folder / "install.sh")
    (folder / "install.sh").chmod(0o755)
    payload = _hash_tree(folder)
    built = datetime.now(UTC)
    release = f"{version}-{built:%Y%m%dT%H%M%S}-{hashlib.sha256(payload.encode()).hexdigest()[:8]}"
    manifest = {
        "release": release,
        "version": str(version),
        "arch": spec.target.arch,
        "python": spec.target.python,
        "glibc": spec.target.glibc,
        "extras": list(spec.extras),
        "built_at": built.isoformat(timespec="seconds"),
        "git": _git_describe(spec.project),
        "wheels": len(wheels),
        "models": model_files,
        "prompt_cache": [p.name for p in cached],
    }
    (folder / BUNDLE_MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    (folder / "SHA256SUMS").write_text(_hash_tree(folder), encoding="utf-8")
    out = spec.out_dir / f"{folder.name}.tar"
    with tarfile.open(out, "w") as tar:
        tar.add(folder, arcname=folder.name)
    shutil.rmtree(work)
    return BundleResult(
        out,
        release,
        len(wheels),
        model_files,
        [p.name for p in cached],
        time.monotonic() - t0,
        notes,
    )
