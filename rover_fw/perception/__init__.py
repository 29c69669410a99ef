"""Perception frontend: frame slicer, vision-language encoders, text cache, result type.

``slicer`` (Frame -> N x 3 x H x W batch + tile std), ``encoders`` (open_clip in
torch, ONNX Runtime on exported towers, ``rover-fw model export``), ``text_cache``
(prompt embeddings on disk), ``frontend`` (``PerceptionFrontend``: Frame ->
``result.Perception``). Importing this package imports neither torch nor the
encoders.
"""
