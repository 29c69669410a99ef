"""Encoders on a tiny random-weight open_clip model, loaded the way users load weights."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hal.tiles import Slicer
from rover_fw.cli import main
from rover_fw.config import load_config_text
from rover_fw.middleware.prompts import load_database
from rover_fw.perception.encoders import EncoderError, WeightsError, build_encoder
from rover_fw.perception.encoders.ort_backend import (
    OrtEncoder,
    pick_providers,
    provider_options,
    session_options,
)
from rover_fw.perception.encoders.probe import (
    REFERENCE_FILE,
    load_reference,
    min_cosine,
    probe_batches,
)

torch = pytest.importorskip("torch")
open_clip = pytest.importorskip("open_clip")

from rover_fw.perception.encoders.export import export_model  # noqa: E402
from rover_fw.perception.encoders.random_weights import (  # noqa: E402
    TINY_MODEL,
    make_random_checkpoint,
    write_model_config,
)
from rover_fw.perception.encoders.tokenizer import (  # noqa: E402
    ClipTokenizer,
    tokenizer_from_open_clip,
)
from rover_fw.perception.encoders.torch_backend import TorchEncoder  # noqa: E402


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("tiny-clip")
    config = write_model_config(root)
    weights = make_random_checkpoint(TINY_MODEL, root / "rover-tiny.pt", config, seed=3)
    onnx = root / "onnx"
    export_model(TINY_MODEL, onnx, weights=str(weights), model_config_file=str(config))
    return {"config": config, "weights": weights, "onnx": onnx, "root": root}


@pytest.fixture(scope="module")
def torch_encoder(tiny: dict[str, Path]) -> TorchEncoder:
    return TorchEncoder(
        TINY_MODEL,
        weights=str(tiny["weights"]),
        model_config_file=str(tiny["config"]),
        device="cpu",
    )


def _cos(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a * b).sum(axis=1)


def test_torch_encoder_gives_unit_vectors(torch_encoder: TorchEncoder) -> None:
    (images,) = probe_batches(torch_encoder.input_spec, (0,))
    out = torch_encoder.encode_images(images)
    assert out.shape == (6, 64) and out.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-5)
    texts = torch_encoder.encode_texts(["a floor", "a wall", "a bear"])
    assert texts.shape == (3, 64)
    np.testing.assert_allclose(np.linalg.norm(texts, axis=1), 1.0, atol=1e-5)
    assert torch_encoder.encode_texts([]).shape == (0, 64)
    assert torch_encoder.input_spec.size == (64, 64)
    with pytest.raises(EncoderError, match=r"N x 3 x 64 x 64"):
        torch_encoder.encode_images(np.zeros((2, 3, 224, 224), np.float32))


def test_model_id_is_the_checkpoint_hash(
    tiny: dict[str, Path], torch_encoder: TorchEncoder
) -> None:
    import hashlib

    digest = hashlib.sha256(tiny["weights"].read_bytes()).hexdigest()
    assert torch_encoder.model_id == f"{TINY_MODEL}@{digest}"
    assert torch_encoder.cache_id == f"{TINY_MODEL}@{digest}/fp32"
    ort_enc = OrtEncoder(tiny["onnx"], model=TINY_MODEL, device="cpu")
    assert ort_enc.cache_id == torch_encoder.cache_id  # fp32 text embeddings are shared


def test_ort_fp32_agrees_with_torch_per_tile(tiny: dict[str, Path], torch_encoder) -> None:
    enc = OrtEncoder(tiny["onnx"], model=TINY_MODEL, device="auto")
    assert enc.providers[-1] == "CPUExecutionProvider"
    (frame_batch,) = probe_batches(enc.input_spec, (11,))
    assert (
        _cos(enc.encode_images(frame_batch), torch_encoder.encode_images(frame_batch)).min()
        >= 0.9999
    )
    prompts = list(load_database("builtin:navigability").prompts[:40])
    assert _cos(enc.encode_texts(prompts), torch_encoder.encode_texts(prompts)).min() >= 0.9999


def test_ort_int8_agrees_with_torch(tiny: dict[str, Path], torch_encoder) -> None:
    enc = OrtEncoder(tiny["onnx"], model=TINY_MODEL, precision="int8", device="cpu")
    assert enc.text_precision == "fp32" and enc.cache_id.endswith("/fp32")
    (batch,) = probe_batches(enc.input_spec, (12,))
    assert _cos(enc.encode_images(batch), torch_encoder.encode_images(batch)).min() >= 0.999
    int8_text = OrtEncoder(tiny["onnx"], model=TINY_MODEL, precision="int8", text_precision="int8")
    assert int8_text.cache_id.endswith("/int8")
    got = int8_text.encode_texts(["a clear floor", "a messy room"])
    assert _cos(got, torch_encoder.encode_texts(["a clear floor", "a messy room"])).min() > 0.99


def test_export_writes_metadata_and_measured_agreement(tiny: dict[str, Path]) -> None:
    meta = json.loads((tiny["onnx"] / "rover-clip.json").read_text())
    assert meta["model"] == TINY_MODEL and meta["embed_dim"] == 64
    assert meta["input"]["size"] == [64, 64]
    assert meta["precisions"] == ["fp32", "int8", "int8-static", "fp16"]
    assert meta["text_precisions"] == ["fp32", "int8"]
    assert meta["agreement_min_cos"]["visual/fp32"] >= 0.9999
    assert meta["agreement_min_cos"]["visual/fp16"] >= 0.999
    names = {p.name for p in tiny["onnx"].iterdir()}
    assert {
        "visual.onnx",
        "text.onnx",
        "visual.int8.onnx",
        "visual.int8-static.onnx",
        "visual.fp16.onnx",
        "text.int8.onnx",
        "tokenizer.json",
        REFERENCE_FILE,
    } <= names


def test_export_stores_torch_embeddings_of_the_probe(tiny, torch_encoder) -> None:
    """The reference a torch-free rover checks each variant against (auto)."""
    stored = load_reference(tiny["onnx"] / REFERENCE_FILE)
    assert stored is not None and stored.shape == (24, 64)
    live = np.concatenate(
        [torch_encoder.encode_images(b) for b in probe_batches(torch_encoder.input_spec)]
    )
    assert min_cosine(stored, live) >= 0.99999
    assert OrtEncoder(tiny["onnx"], model=TINY_MODEL, device="cpu").reference() is not None


@pytest.mark.parametrize("precision", ["int8-static", "fp16"])
def test_ort_static_int8_and_fp16_towers_agree_with_torch(tiny, torch_encoder, precision) -> None:
    """fp16 is the GPU file; run here on the CPU provider (basic fusions) to check the graph."""
    enc = OrtEncoder(tiny["onnx"], model=TINY_MODEL, precision=precision, device="cpu")
    batches = probe_batches(enc.input_spec)
    got = np.concatenate([enc.encode_images(b) for b in batches])
    ref = np.concatenate([torch_encoder.encode_images(b) for b in batches])
    assert min_cosine(got, ref) >= 0.999
    assert enc.cache_id == torch_encoder.cache_id  # text stays fp32: one shared text cache


def test_the_batch_reaches_the_runtime_without_a_copy(tiny) -> None:
    enc = OrtEncoder(tiny["onnx"], model=TINY_MODEL, device="cpu")
    (batch,) = probe_batches(enc.input_spec, (0,))
    assert np.shares_memory(enc.check_batch(batch), batch)


def test_torch_free_tokenizer_equals_open_clip() -> None:
    reference = open_clip.get_tokenizer("ViT-B-32")
    ours = ClipTokenizer(tokenizer_from_open_clip(reference))
    texts = [
        *load_database("builtin:navigability").prompts,
        "A Brown TEDDY-bear's toy!",
        "Caf\u00e9 &amp; cr\u00e8me 123 \u2014 \u00fcber",
        "  spaces\t\nand tabs ",
        "don't you'll we've",
        "x " * 100,  # truncated to the context length with EOT kept
        "",
    ]
    np.testing.assert_array_equal(ours(texts), reference(texts).numpy())


def test_importing_the_ort_path_does_not_import_torch_or_openvino(tiny: dict[str, Path]) -> None:
    code = f"""
import sys
import numpy as np
from rover_fw.perception.encoders.ort_backend import OrtEncoder
from rover_fw.runtime.clip_source import PerceptionFrontend
from rover_fw.cli import build_parser
build_parser()
from rover_fw.config import load_config_text
from rover_fw.perception.encoders import build_encoder
enc = OrtEncoder({str(tiny["onnx"])!r}, model={TINY_MODEL!r})
enc.encode_images(np.zeros((2, 3, 64, 64), np.float32))
enc.encode_texts(["a floor"])
auto = build_encoder(load_config_text(
    "pipeline: {{encoder: onnx, precision: auto, auto_cache: null, "
    "model: {TINY_MODEL}, weights: {tiny["onnx"]!s}}}"
).pipeline)
auto.encode_images(np.zeros((2, 3, 64, 64), np.float32))
heavy = sorted(
    m for m in ("torch", "open_clip", "torchvision", "openvino") if m in sys.modules
)
print("HEAVY", heavy)
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert out.returncode == 0, out.stderr
    assert "HEAVY []" in out.stdout


def test_missing_weights_file_names_path_and_model(tmp_path: Path, tiny) -> None:
    missing = tmp_path / "nope.pt"
    with pytest.raises(WeightsError, match=rf"{missing}: no such weights file .*for {TINY_MODEL}"):
        TorchEncoder(TINY_MODEL, weights=str(missing), model_config_file=str(tiny["config"]))


def test_corrupt_weights_file_names_path_and_model(tmp_path: Path, tiny) -> None:
    bad = tmp_path / "corrupt.pt"
    bad.write_bytes(tiny["weights"].read_bytes()[:5000])  # truncated download
    with pytest.raises(
        WeightsError, match=rf"{bad}: not a usable checkpoint for model {TINY_MODEL}"
    ):
        TorchEncoder(TINY_MODEL, weights=str(bad), model_config_file=str(tiny["config"]))
    other = tmp_path / "other.json"
    other.write_text(json.dumps({**json.loads(tiny["config"].read_text()), "embed_dim": 32}))
    wrong = tmp_path / "wrong-arch.pt"
    wrong_cfg = write_model_config(tmp_path / "cfg", "rover-tiny-32", json.loads(other.read_text()))
    make_random_checkpoint("rover-tiny-32", wrong, wrong_cfg)
    with pytest.raises(
        WeightsError, match=rf"{wrong}: not a usable checkpoint for model {TINY_MODEL}"
    ):
        TorchEncoder(TINY_MODEL, weights=str(wrong), model_config_file=str(tiny["config"]))


def test_model_name_and_config_errors(tmp_path: Path, tiny) -> None:
    with pytest.raises(WeightsError, match=r"unknown open_clip model 'ViT-B-33' \(did you mean"):
        TorchEncoder("ViT-B-33", weights=str(tiny["weights"]))
    with pytest.raises(WeightsError, match="defines model 'rover-tiny' .* configured model is 'x'"):
        TorchEncoder("x", weights=str(tiny["weights"]), model_config_file=str(tiny["config"]))
    garbage = tmp_path / "g.json"
    garbage.write_text("{not json")
    with pytest.raises(WeightsError, match=rf"{garbage}: not a JSON model config"):
        TorchEncoder("g", weights=str(tiny["weights"]), model_config_file=str(garbage))
    with pytest.raises(EncoderError, match="int8 runs on ONNX Runtime only"):
        TorchEncoder(TINY_MODEL, weights=str(tiny["weights"]), precision="int8")
    with pytest.raises(EncoderError, match="fp16 needs CUDA"):
        TorchEncoder(TINY_MODEL, weights=str(tiny["weights"]), precision="fp16", device="cpu")


def test_pretrained_tag_missing_from_the_hub_cache_says_what_to_do(tmp_path, monkeypatch) -> None:
    import huggingface_hub.constants

    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_CACHE", str(tmp_path / "hub"))
    with pytest.raises(WeightsError, match=r"ViT-B-32/laion2b_s34b_b79k are not in the hub cache"):
        TorchEncoder("ViT-B-32", pretrained="laion2b_s34b_b79k", device="cpu")
    with pytest.raises(WeightsError, match=r"unknown pretrained tag 'nope' .*laion2b_s34b_b79k"):
        TorchEncoder("ViT-B-32", pretrained="nope", device="cpu")


def test_pretrained_tag_loads_from_the_hub_cache(tiny, tmp_path, monkeypatch) -> None:
    import hashlib

    import huggingface_hub.constants

    from rover_fw.perception.encoders import open_clip_loader

    snapshot = tmp_path / "hub" / "models--rover--tiny-clip" / "snapshots" / "abc123"
    snapshot.mkdir(parents=True)
    (snapshot.parents[1] / "refs").mkdir()
    (snapshot.parents[1] / "refs" / "main").write_text("abc123")
    (snapshot / "open_clip_pytorch_model.bin").write_bytes(tiny["weights"].read_bytes())
    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_CACHE", str(tmp_path / "hub"))
    real = open_clip_loader.open_clip.get_pretrained_cfg
    monkeypatch.setattr(
        open_clip_loader.open_clip,
        "get_pretrained_cfg",
        lambda name, tag: {"hf_hub": "rover/tiny-clip/"} if tag == "test" else real(name, tag),
    )
    enc = TorchEncoder(
        TINY_MODEL, pretrained="test", model_config_file=str(tiny["config"]), device="cpu"
    )
    digest = hashlib.sha256(tiny["weights"].read_bytes()).hexdigest()
    assert enc.model_id == f"{TINY_MODEL}@{digest}"  # same weights, same cache key as --weights


def test_ort_errors_name_the_path_and_model(tmp_path: Path, tiny) -> None:
    with pytest.raises(
        WeightsError, match=rf"{tmp_path / 'none'}: no such ONNX model directory .*ViT-B-32"
    ):
        OrtEncoder(tmp_path / "none", model="ViT-B-32")
    with pytest.raises(WeightsError, match=rf"holds an export of {TINY_MODEL}, expected ViT-B-32"):
        OrtEncoder(tiny["onnx"], model="ViT-B-32")
    broken = tmp_path / "broken"
    broken.mkdir()
    with pytest.raises(WeightsError, match=r"rover-clip.json: missing"):
        OrtEncoder(broken, model=TINY_MODEL)
    for name in ("rover-clip.json", "tokenizer.json"):
        (broken / name).write_bytes((tiny["onnx"] / name).read_bytes())
    (broken / "visual.onnx").write_bytes(b"\x08\x07garbage")
    with pytest.raises(
        WeightsError,
        match=rf"visual.onnx: not a usable ONNX model for the visual tower of {TINY_MODEL}",
    ):
        OrtEncoder(broken, model=TINY_MODEL)
    (broken / "visual.onnx").write_bytes((tiny["onnx"] / "visual.onnx").read_bytes())
    with pytest.raises(WeightsError, match=r"visual.int8.onnx: missing"):
        OrtEncoder(broken, model=TINY_MODEL, precision="int8")
    enc = OrtEncoder(broken, model=TINY_MODEL)
    with pytest.raises(WeightsError, match=r"text.onnx: missing"):
        enc.encode_texts(["a floor"])
    (broken / "rover-clip.json").write_text("[1, 2]")
    with pytest.raises(WeightsError, match="unreadable export metadata"):
        OrtEncoder(broken, model=TINY_MODEL)


def test_execution_provider_choice() -> None:
    gpu = ["TensorrtExecutionProvider", "CUDAExecutionProvider", "CPUExecutionProvider"]
    assert pick_providers("auto", "fp32", gpu) == gpu
    assert pick_providers("auto", "int8", gpu) == gpu[1:]  # dynamic int8 is no TensorRT graph
    assert pick_providers("auto", "int8-static", gpu) == gpu  # QDQ is one
    trt, cuda, cpu = provider_options(gpu, "fp16")
    assert trt[0] == "TensorrtExecutionProvider" and trt[1]["trt_fp16_enable"] is True
    assert trt[1]["trt_int8_enable"] is False and trt[1]["trt_engine_cache_enable"] is True
    assert provider_options(gpu, "int8-static")[0][1]["trt_int8_enable"] is True
    assert (cuda, cpu) == ("CUDAExecutionProvider", "CPUExecutionProvider")
    basic = session_options(2, "fp16", cpu=True)
    assert basic.graph_optimization_level == basic.graph_optimization_level.ORT_ENABLE_BASIC
    assert session_options(2, "fp16", cpu=False).intra_op_num_threads == 2
    assert pick_providers("cpu", "fp32", gpu) == ["CPUExecutionProvider"]
    assert pick_providers("auto", "fp32", ["CPUExecutionProvider"]) == ["CPUExecutionProvider"]
    with pytest.raises(EncoderError, match="no GPU provider"):
        pick_providers("cuda", "fp32", ["CPUExecutionProvider"])


def test_build_encoder_from_config(tiny: dict[str, Path]) -> None:
    onnx_cfg = load_config_text(
        f"pipeline: {{encoder: onnx, model: {TINY_MODEL}, weights: '{tiny['onnx']}', "
        "precision: int8}"
    )
    enc = build_encoder(onnx_cfg.pipeline)
    assert isinstance(enc, OrtEncoder) and enc.precision == "int8"
    assert Slicer(spec=enc.input_spec).slice  # the slicer takes the model's input spec
    torch_cfg = load_config_text(
        f"pipeline: {{encoder: torch, model: {TINY_MODEL}, weights: '{tiny['weights']}', "
        f"model_config_file: '{tiny['config']}', device: cpu}}"
    )
    assert isinstance(build_encoder(torch_cfg.pipeline), TorchEncoder)
    with pytest.raises(WeightsError, match="pipeline.weights is not set"):
        build_encoder(load_config_text("pipeline: {encoder: onnx}").pipeline)
    with pytest.raises(WeightsError, match="openvino but pipeline.weights is not set"):
        build_encoder(load_config_text("pipeline: {encoder: openvino}").pipeline)


def test_cli_model_export_and_random_checkpoint(tmp_path: Path, tiny, capsys) -> None:
    ckpt = tmp_path / "r.pt"
    args = ["--model", TINY_MODEL, "--model-config", str(tiny["config"])]
    assert main(["model", "random-checkpoint", *args, "--out", str(ckpt)]) == 0
    assert "NOT a trained model" in capsys.readouterr().out
    out_dir = tmp_path / "export"
    assert (
        main(["model", "export", *args, "--weights", str(ckpt), "--out", str(out_dir), "--no-int8"])
        == 0
    )
    printed = capsys.readouterr().out
    assert "visual/fp32" in printed and "int8" not in printed
    assert OrtEncoder(out_dir, model=TINY_MODEL).embed_dim == 64
    assert (
        main(["model", "export", *args, "--weights", str(tmp_path / "x.pt"), "--out", str(out_dir)])
        == 2
    )
    assert "no such weights file" in capsys.readouterr().err
    assert main(["model", "export", "--model", TINY_MODEL, "--out", str(out_dir)]) == 2


def test_only_the_clip_bpe_tokenizer_is_exported() -> None:
    from open_clip.tokenizer import SimpleTokenizer

    with pytest.raises(ValueError, match="only open_clip's CLIP BPE tokenizer"):
        tokenizer_from_open_clip(SimpleTokenizer(clean="canonicalize"))
    with pytest.raises(ValueError, match="this model uses object"):
        tokenizer_from_open_clip(object())
