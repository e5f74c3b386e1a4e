"""CLI of cg.features; bad input (a FeatureError, a config error) prints one line and exits 2.

  python -m cg.features synth --out DIR [--objects N] [--images-per-object M] [--seed S] [--size PX]
                              [--generic-names]
  python -m cg.features extract [HYDRA_OVERRIDES ...]      e.g. arch=rn50 images=/data/irona
  python -m cg.features import-released [--arch vit] [--store PATH] [HYDRA_OVERRIDES ...]
"""
from __future__ import annotations

import argparse
import logging
import sys

from cg.errors import CommandLine, reported
from cg.features.errors import FeatureError

DEFAULT_OBJECTS = 5  # objects a synthetic tree gets without --objects


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; returns 0, or exits 2 after a one-line error."""
    parser = _parser()
    args, overrides = parser.parse_known_args(argv)
    if overrides and args.command == "synth":
        parser.error(f"unrecognized arguments: {' '.join(overrides)}")
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("cg").setLevel(logging.INFO)  # open_clip logs every build step at INFO on the root logger
    with reported():
        args.run(args, overrides)
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = CommandLine(prog="python -m cg.features", description="CLIP image/text feature stores")
    commands = parser.add_subparsers(dest="command", required=True)
    synth = commands.add_parser("synth", help="write a synthetic IRONA-style image tree <out>/<object>/<i>.jpg")
    synth.add_argument("--out", required=True, help="folder to write into")
    synth.add_argument("--objects", type=int, default=DEFAULT_OBJECTS,
                       help=f"number of objects (default {DEFAULT_OBJECTS}), the first of objects.txt")
    synth.add_argument("--images-per-object", type=int, default=4)
    synth.add_argument("--seed", type=int, default=0)
    synth.add_argument("--size", type=int, default=64, help="image side in pixels")
    synth.add_argument("--generic-names", action="store_true",
                       help="name objects object_000, ... (extract then needs extract.objects=folders)")
    synth.set_defaults(run=_synth)
    extract = commands.add_parser("extract", help="encode images= and the room/object names into a store; "
                                                  "other arguments are Hydra overrides")
    extract.set_defaults(run=_extract)
    released = commands.add_parser("import-released", help="convert the released per-image ViT-H/14 features")
    released.add_argument("--arch", default="vit", help="arch config (only vit has released image features)")
    released.add_argument("--store", default=None, help="output store (default under paths.features_dir)")
    released.set_defaults(run=_import_released)
    return parser


def _synth(args: argparse.Namespace, _overrides: list[str]) -> None:
    from cg.features.synth import synth_tree

    if args.objects < 1:
        raise FeatureError(f"--objects {args.objects}: expected at least 1")
    # named like the CLIPGraphs objects, the tree is what extract's defaults (extract.objects=data) expect
    names = [f"object_{i:03d}" for i in range(args.objects)] if args.generic_names else _data_objects()[:args.objects]
    try:
        paths = synth_tree(args.out, names, args.images_per_object, args.seed, args.size)
    except OSError as error:
        raise FeatureError(f"--out {args.out}: cannot write there ({error.strerror}: {error.filename})") from None
    print(f"wrote {len(paths)} images of {len(names)} objects under {args.out}")


def _data_objects() -> list[str]:
    from cg import data

    try:
        return data.objects()
    except data.DataError as err:
        raise FeatureError(f"synth names its objects from objects.txt: {err}; or pass --generic-names") from err


def _extract(_args: argparse.Namespace, overrides: list[str]) -> None:
    from cg.features.extract import compose_config, extract_features

    summary = extract_features(compose_config(overrides))
    print(f"store: {summary.store}")
    print(f"images: {summary.images} ({summary.encoded} encoded, {summary.reused} from the cache)")
    if summary.skipped:
        listed = "; ".join(f"{image_id} ({reason})" for image_id, reason in summary.skipped[:10])
        print(f"skipped {len(summary.skipped)} unreadable images: {listed}")
    if summary.skipped_folders:
        print(f"skipped {len(summary.skipped_folders)} folders that are not known objects: "
              f"{', '.join(summary.skipped_folders[:10])}")
    if summary.ignored_files:
        print(f"ignored {summary.ignored_files} files that are not images")


def _import_released(args: argparse.Namespace, overrides: list[str]) -> None:
    from cg.features.extract import compose_config
    from cg.features.released import import_released

    path, features = import_released(compose_config([f"arch={args.arch}", *overrides]), args.store)
    print(f"store: {path} ({features.images.shape[0]} images, {len(features.object_names)} objects)")


if __name__ == "__main__":
    sys.exit(main())
