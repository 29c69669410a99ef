"""``encoder/precision: auto``, the OpenVINO backend and the CPU features that steer them.

The choice logic is checked with fake encoders and a fake clock (nothing here depends
on how fast this machine is, or on which variant wins on it); the real measurement
runs on the tiny export and is checked for consistency with its own trials, which
holds on AVX2-only CPUs and on VNNI/AMX ones alike.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from hal.tiles import InputSpec
from rover_fw.config import load_config_text
from rover_fw.config.schema import Pipeline
from rover_fw.perception.encoders import EncoderError, build_encoder
from rover_fw.perception.encoders.auto import (
    AutoChoice,
    Candidate,
    Trial,
    candidates,
    choose,
    measure,
    pick,
)
from rover_fw.perception.encoders.base import Encoder, ModelInfo
from rover_fw.perception.encoders.cpu import CpuInfo, cpu_info, parse_cpuinfo
from rover_fw.perception.encoders.probe import PROBE_SEEDS, camera_frame, min_cosine

TINY = "rover-tiny"
SPEC = InputSpec(size=(8, 8))
X86 = "model name\t: Intel(R) Xeon(R)\nflags\t\t: fpu sse avx2 fma avx512f avx512_vnni amx_int8\n"
ARM = "processor\t: 0\nFeatures\t: fp asimd asimddp i8mm bf16\nCPU part\t: 0xd4f\n"


def _pipeline(text: str) -> Pipeline:
    return load_config_text(f"pipeline: {{{text}}}").pipeline


def test_cpuinfo_flags_on_x86_and_arm() -> None:
    model, flags = parse_cpuinfo(X86)
    assert model == "Intel(R) Xeon(R)" and {"avx2", "avx512_vnni", "amx_int8"} <= flags
    assert parse_cpuinfo(ARM)[1] >= {"asimddp", "i8mm", "bf16"}
    assert CpuInfo("x", 2, ("avx2", "avx512_vnni", "amx_int8")).int8_dot == "AMX-INT8"
    assert CpuInfo("x", 2, ("avx2",)).int8_dot.startswith("none (AVX2")
    assert CpuInfo("x", 4, ("asimddp",)).int8_dot == "ARM dot product"
    here = cpu_info()
    assert here.cores >= 1 and here.model and here.describe().startswith(here.model)


def test_candidates_follow_the_weights_the_config_and_the_machine(tiny_clip_onnx: Path) -> None:
    export = f"weights: '{tiny_clip_onnx}'"
    labels = [c.label for c in candidates(_pipeline(export), frozenset(), has_bf16=True)]
    assert labels[:3] == ["onnx fp32 (cpu)", "onnx int8 (cpu)", "onnx int8-static (cpu)"]
    assert labels[3:] == [
        "openvino fp32 (cpu)",
        "openvino bf16 (cpu)",
        "openvino int8-static (cpu)",
    ]
    no_bf16 = candidates(_pipeline(export), frozenset(), has_bf16=False)
    assert "openvino bf16 (cpu)" not in [c.label for c in no_bf16]
    onnx_only = candidates(_pipeline(f"encoder: onnx, {export}"), frozenset(), True)
    assert {c.backend for c in onnx_only} == {"onnx"}
    static = candidates(_pipeline(f"precision: int8-static, {export}"), frozenset(), True)
    assert {(c.backend, c.precision) for c in static} == {
        ("onnx", "int8-static"),
        ("openvino", "int8-static"),
    }
    gpu = candidates(_pipeline(export), frozenset({"onnx"}), True)
    assert [c.label for c in gpu if c.device == "cuda"] == [
        "onnx fp32 (cuda)",
        "onnx fp16 (cuda)",
        "onnx int8-static (cuda)",
    ]
    assert candidates(_pipeline(f"device: cuda, {export}"), frozenset(), True) == []
    torch_weights = candidates(_pipeline("weights: /some/checkpoint.pt"), frozenset(), True)
    assert torch_weights == [Candidate("torch", "fp32", "cpu")]


class FakeEncoder(Encoder):
    """Returns the reference bent by ``angle`` (so cos = cos(angle)); each call costs ``cost``."""

    def __init__(self, reference: np.ndarray, angle: float, cost: float, clock: list[float]):
        self.info = ModelInfo("fake", "0", reference.shape[1], input=SPEC)
        self._ref, self._angle, self._cost, self._clock = reference, angle, cost, clock
        self._calls = itertools.count()

    def encode_images(self, batch: np.ndarray) -> np.ndarray:
        self._clock[0] += self._cost
        n = next(self._calls) % len(PROBE_SEEDS)  # probe batches first, then the timed grid
        ref = self._ref[6 * n : 6 * n + len(batch)]
        other = np.roll(ref, 1, axis=1)
        other -= (other * ref).sum(1, keepdims=True) * ref
        other /= np.linalg.norm(other, axis=1, keepdims=True)
        return np.cos(self._angle) * ref + np.sin(self._angle) * other

    def encode_texts(self, texts: Sequence[str]) -> np.ndarray:
        raise NotImplementedError


def _probe(spec: InputSpec) -> list[np.ndarray]:
    return [np.zeros((6, 3, *spec.size), np.float32) for _ in PROBE_SEEDS]


def _reference() -> np.ndarray:
    v = np.random.default_rng(0).normal(size=(24, 16))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_measure_and_pick_take_the_fastest_that_agrees() -> None:
    ref, clock = _reference(), [0.0]
    specs = {  # candidate -> (angle: agreement cos(angle), seconds per call)
        Candidate("onnx", "fp32", "cpu"): (0.0, 0.40),
        Candidate("onnx", "int8", "cpu"): (0.02, 0.05),  # cos 0.9998: agrees, fastest
        Candidate("onnx", "int8-static", "cpu"): (0.2, 0.01),  # cos 0.98: fastest, refused
        Candidate("openvino", "bf16", "cpu"): (0.01, 0.10),
    }
    broken = Candidate("openvino", "int8-static", "cpu")

    def build(c: Candidate) -> Encoder:
        if c == broken:
            raise RuntimeError("plugin refused the graph")
        return FakeEncoder(ref, *specs[c], clock)

    trials = measure(
        [*specs, broken], build, ref, tiles=6, clock=lambda: clock[0], probe_for=_probe
    )
    by = {t.candidate: t for t in trials}
    assert by[broken].error == "RuntimeError: plugin refused the graph"
    assert by[Candidate("onnx", "int8", "cpu")].seconds == pytest.approx(0.05)
    assert by[Candidate("onnx", "int8-static", "cpu")].agreement < 0.999
    assert pick(trials, 0.999) == Candidate("onnx", "int8", "cpu")
    assert pick(trials, 0.97) == Candidate("onnx", "int8-static", "cpu")  # it passes there
    # no stored reference: the first candidate's own embeddings are the reference
    first = measure(list(specs)[1:2], build, None, 6, clock=lambda: clock[0], probe_for=_probe)
    assert first[0].agreement == pytest.approx(1.0)


def test_pick_explains_when_nothing_qualifies() -> None:
    c = Candidate("onnx", "fp32", "cpu")
    with pytest.raises(EncoderError, match=r"could be built: WeightsError: no export"):
        pick(
            [Trial(c, error="WeightsError: no export"), Trial(c, error="WeightsError: no export")],
            0.999,
        )
    low = [Trial(c, agreement=0.99, seconds=0.1), Trial(c, error="boom")]
    with pytest.raises(EncoderError, match=r"reaches agreement 0.999 here .*cos 0.99000.*boom"):
        pick(low, 0.999)
    tie = [Trial(c, 1.0, 0.1), Trial(Candidate("onnx", "int8", "cpu"), 1.0, 0.1)]
    assert pick(tie, 0.999) == c  # ties: the earlier (fp32 first) candidate


def test_choice_survives_the_cache_round_trip() -> None:
    c = Candidate("openvino", "int8-static", "cpu")
    choice = AutoChoice(c, [Trial(c, 0.9997, 0.07)], "torch fp32 (export probe)", 0.999)
    back = AutoChoice.from_json(json.loads(json.dumps(choice.to_json())))
    assert back.chosen == c and back.cached and back.trials == choice.trials
    assert "openvino int8-static (cpu), 70 ms per grid, cos 0.99970" in back.summary()


def test_auto_on_the_tiny_export_is_consistent_and_cached(tiny_clip_onnx, tmp_path) -> None:
    """On any CPU: the chosen variant agrees, and no agreeing variant was measured faster."""
    cache = tmp_path / "choice.json"
    pipe = _pipeline(f"model: {TINY}, weights: '{tiny_clip_onnx}', auto_cache: '{cache}'")
    first = choose(pipe, build_encoder)
    assert first.reference == "torch fp32 (export probe)" and not first.cached
    agreeing = [t for t in first.trials if t.passed(pipe.min_agreement)]
    assert first.trial() in agreeing
    assert first.trial().seconds == min(t.seconds for t in agreeing)
    fp32 = next(t for t in first.trials if t.candidate == Candidate("onnx", "fp32", "cpu"))
    assert fp32.agreement >= 0.9999
    again = choose(pipe, build_encoder)
    assert again.cached and again.chosen == first.chosen
    stricter = choose(pipe.model_copy(update={"min_agreement": 0.9999}), build_encoder)
    assert not stricter.cached  # another key: measured again
    encoder = build_encoder(pipe)
    assert encoder.precision == first.chosen.precision
    assert "chosen by auto" in encoder.describe() and "(cached)" in encoder.describe()


def test_an_explicit_choice_is_not_measured(tiny_clip_onnx, tmp_path) -> None:
    pipe = _pipeline(
        f"encoder: onnx, precision: fp32, model: {TINY}, weights: '{tiny_clip_onnx}', "
        f"auto_cache: '{tmp_path / 'c.json'}'"
    )
    assert build_encoder(pipe).chosen_by is None
    assert not (tmp_path / "c.json").exists()


VNNI = not cpu_info().int8_dot.startswith("none")
NO_VNNI = "int8 without VNNI/AMX sums u8 x s8 pairs in saturating 16 bits: agreement may fall "
NO_VNNI += "below 0.999 there, and auto then refuses the variant (checked by the test above)"


@pytest.mark.parametrize(
    "precision",
    [
        "fp32",
        "bf16",
        pytest.param("int8-static", marks=pytest.mark.skipif(not VNNI, reason=NO_VNNI)),
    ],
)
def test_openvino_agrees_with_onnx_runtime(tiny_clip_onnx: Path, precision: str) -> None:
    ov = pytest.importorskip("openvino")
    from rover_fw.perception.encoders.ort_backend import OrtEncoder
    from rover_fw.perception.encoders.ov_backend import OpenVinoEncoder, has_bf16
    from rover_fw.perception.encoders.probe import probe_batches

    if precision == "bf16" and not has_bf16(ov.Core()):
        with pytest.raises(EncoderError, match="bf16 needs a CPU with AVX512-BF16 or AMX"):
            OpenVinoEncoder(tiny_clip_onnx, model=TINY, precision=precision)
        return
    ort_fp32 = OrtEncoder(tiny_clip_onnx, model=TINY, device="cpu")
    batches = probe_batches(ort_fp32.input_spec)
    ref = np.concatenate([ort_fp32.encode_images(b) for b in batches])
    enc = OpenVinoEncoder(tiny_clip_onnx, model=TINY, precision=precision)
    got = np.concatenate([enc.encode_images(b) for b in batches])
    assert min_cosine(got, ref) >= (0.9999 if precision == "fp32" else 0.999)
    assert enc.cache_id == ort_fp32.cache_id  # text fp32 in both: one text cache


def test_openvino_text_tower_and_refusals(tiny_clip_onnx: Path) -> None:
    pytest.importorskip("openvino")
    from rover_fw.perception.encoders.ort_backend import OrtEncoder
    from rover_fw.perception.encoders.ov_backend import OpenVinoEncoder

    prompts = ["a clear floor", "a messy room", "a brown teddy bear"]
    text = OpenVinoEncoder(tiny_clip_onnx, model=TINY).encode_texts(prompts)
    ref = OrtEncoder(tiny_clip_onnx, model=TINY, device="cpu").encode_texts(prompts)
    assert min_cosine(text, ref) >= 0.9999
    with pytest.raises(EncoderError, match="precision must be one of fp32, bf16, int8-static"):
        OpenVinoEncoder(tiny_clip_onnx, model=TINY, precision="int8")
    with pytest.raises(EncoderError, match="OpenVINO runs on the CPU here"):
        OpenVinoEncoder(tiny_clip_onnx, model=TINY, device="cuda")


def test_probe_frames_are_fixed() -> None:
    a, b = camera_frame(0), camera_frame(0)
    assert a.shape == (480, 640, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, camera_frame(1))
