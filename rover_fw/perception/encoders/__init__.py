"""Vision-language encoders behind one interface (:class:`Encoder`).

:func:`build_encoder` picks the backend from the ``pipeline`` config section and
imports it lazily: the ONNX Runtime path never imports torch.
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

    ``encoder: onnx`` needs ``weights`` = an export directory (``rover-fw model
    export``); ``encoder: torch`` takes ``weights`` = a checkpoint file, or else the
    ``pretrained`` tag from the open_clip hub cache.
    """
    if pipeline.encoder == "onnx":
        from rover_fw.perception.encoders.ort_backend import OrtEncoder  # noqa: PLC0415

        if pipeline.weights is None:
            raise WeightsError(
                "pipeline.encoder is onnx but pipeline.weights is not set: export "
                f"{pipeline.model} with `rover-fw model export` and point weights at that directory"
            )
        return OrtEncoder(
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
