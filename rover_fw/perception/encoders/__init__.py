"""Vision-language encoders behind one interface (:class:`Encoder`).

:func:`build_encoder` picks the backend from the ``pipeline`` config section and
imports it lazily: the ONNX Runtime path never imports torch or OpenVINO.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rover_fw.perception.encoders.base import (
    Encoder,
    EncoderError,
    ModelInfo,
    WeightsError,
    unit_rows,
)

if TYPE_CHECKING:
    from rover_fw.config.schema import Pipeline

__all__ = ["Encoder", "EncoderError", "ModelInfo", "WeightsError", "build_encoder", "unit_rows"]


def build_encoder(pipeline: Pipeline) -> Encoder:
    """The encoder the config asks for.

    ``encoder: onnx`` / ``openvino`` need ``weights`` = an export directory (``rover-fw
    model export``); ``encoder: torch`` takes ``weights`` = a checkpoint file, or else the
    ``pretrained`` tag from the open_clip hub cache. ``auto`` in ``encoder`` or
    ``precision`` measures the candidates on this machine (``auto.py``).
    """
    if pipeline.encoder in ("onnx", "openvino") and pipeline.weights is None:
        raise WeightsError(
            f"pipeline.encoder is {pipeline.encoder} but pipeline.weights is not set: export "
            f"{pipeline.model} with `rover-fw model export` and point weights at that directory"
        )
    if "auto" in (pipeline.encoder, pipeline.precision):
        from rover_fw.perception.encoders.auto import choose, fixed  # noqa: PLC0415

        choice = choose(pipeline, build_encoder)
        encoder = build_encoder(fixed(pipeline, choice.chosen))
        encoder.chosen_by = choice.summary()
        return encoder
    if pipeline.encoder in ("onnx", "openvino"):
        if pipeline.encoder == "onnx":
            from rover_fw.perception.encoders.ort_backend import OrtEncoder  # noqa: PLC0415

            backend: type[Encoder] = OrtEncoder
        else:
            try:
                from rover_fw.perception.encoders.ov_backend import (  # noqa: PLC0415
                    OpenVinoEncoder,
                )
            except ImportError as exc:
                raise EncoderError(
                    f"pipeline.encoder openvino needs the openvino package: {exc}"
                ) from None
            backend = OpenVinoEncoder
        return backend(  # type: ignore[call-arg]
            pipeline.weights,
            model=pipeline.model,
            precision=pipeline.precision,
            device=pipeline.device,
            resize_mode=pipeline.tile_resize,
            threads=pipeline.encoder_threads,
        )
    try:
        from rover_fw.perception.encoders.torch_backend import TorchEncoder  # noqa: PLC0415
    except ImportError as exc:
        raise EncoderError(
            f"pipeline.encoder torch needs the clip extra (torch, open-clip-torch): {exc}"
        ) from None
    return TorchEncoder(
        pipeline.model,
        pretrained=pipeline.pretrained,
        weights=pipeline.weights,
        model_config_file=pipeline.model_config_file,
        device=pipeline.device,
        precision=pipeline.precision,
        resize_mode=pipeline.tile_resize,
        threads=pipeline.encoder_threads,
    )
