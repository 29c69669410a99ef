"""``rover-fw model``: export open_clip towers to ONNX, or make a random-weight checkpoint.

Both need the ``clip`` extra (torch, open-clip-torch, onnx); the rover that only
runs the export needs neither.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rover_fw.perception.encoders.base import EncoderError


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("model", help="export CLIP models for ONNX Runtime")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    export = actions.add_parser(
        "export", help="write visual and text towers (fp32 + int8) and the tokenizer to --out"
    )
    export.add_argument("--model", default="ViT-B-32", help="open_clip model name")
    source = export.add_mutually_exclusive_group()
    source.add_argument("--pretrained", help="open_clip pretrained tag (from the hub cache)")
    source.add_argument("--weights", help="local open_clip checkpoint (.pt/.bin/.safetensors)")
    export.add_argument("--model-config", help="open_clip model JSON for a custom architecture")
    export.add_argument("--out", required=True, help="export directory (pipeline.weights)")
    export.add_argument("--no-int8", action="store_true", help="skip the int8 towers")
    export.set_defaults(func=_export)
    rand = actions.add_parser(
        "random-checkpoint", help="save a random-weight checkpoint (tests, benchmarks, dry runs)"
    )
    rand.add_argument("--model", default="ViT-B-32", help="open_clip model name")
    rand.add_argument("--model-config", help="open_clip model JSON for a custom architecture")
    rand.add_argument("--seed", type=int, default=0)
    rand.add_argument("--out", required=True, help="checkpoint file to write")
    rand.set_defaults(func=_random)


def _export(args: argparse.Namespace) -> int:
    try:
        from rover_fw.perception.encoders.export import export_model
    except ImportError as exc:
        print(
            f"error: model export needs the clip extra (torch, open-clip-torch, onnx): {exc}",
            file=sys.stderr,
        )
        return 2
    pretrained = args.pretrained
    if args.weights is None and pretrained is None:
        print("error: give --pretrained TAG or --weights PATH", file=sys.stderr)
        return 2
    try:
        report = export_model(
            args.model,
            Path(args.out),
            pretrained=pretrained,
            weights=args.weights,
            model_config_file=args.model_config,
            int8=not args.no_int8,
        )
    except EncoderError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"exported {args.model} to {report.out_dir} in {report.seconds:.1f} s")
    for name in report.files:
        size = (report.out_dir / name).stat().st_size / 1e6
        print(f"  {name:<22} {size:9.1f} MB")
    print("agreement with torch (min cosine over a fixed probe batch):")
    for key, cos in report.agreement.items():
        print(f"  {key:<14} {cos:.6f}")
    return 0


def _random(args: argparse.Namespace) -> int:
    try:
        from rover_fw.perception.encoders.random_weights import make_random_checkpoint
    except ImportError as exc:
        print(f"error: needs the clip extra (torch, open-clip-torch): {exc}", file=sys.stderr)
        return 2
    config = Path(args.model_config) if args.model_config else None
    try:
        path = make_random_checkpoint(args.model, Path(args.out), config, seed=args.seed)
    except EncoderError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote random-weight {args.model} checkpoint {path} (NOT a trained model)")
    return 0
