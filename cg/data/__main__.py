"""Command line: ``python -m cg.data fetch [--source URL|DIR] [--dest DIR] [--include-large]`` and ``verify``."""
from __future__ import annotations

import argparse
import sys

from cg.data.fetch import fetch, verify
from cg.data.manifest import load_manifest
from cg.data.paths import CACHE_ENV, SOURCE_ENV, cache_dir, cached_path
from cg.errors import CommandLine, reported


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns 0, or exits 2 after printing the DataError in one line."""
    args = _parser().parse_args(argv)
    with reported():
        if args.command == "fetch":
            _fetch(args)
        else:
            _verify(args)
    return 0


def _fetch(args: argparse.Namespace) -> None:
    written = set(fetch(source=args.source, dest=args.dest, include_large=args.include_large, progress=not args.quiet))
    for entry in load_manifest():
        if entry.large and not args.include_large:
            continue
        path = cached_path(entry, args.dest)
        print(f"{'fetched' if path in written else 'up to date'}: {entry.path}")
    print(f"{len(written)} fetched into {cache_dir(args.dest)}")


def _verify(args: argparse.Namespace) -> None:
    good = verify(dest=args.dest, include_large=args.include_large)
    print(f"{len(good)} files verified in {cache_dir(args.dest)}")


def _parser() -> argparse.ArgumentParser:
    parser = CommandLine(prog="python -m cg.data", description="Fetch and verify the cg data files.")
    commands = parser.add_subparsers(dest="command", required=True)
    fetch_cmd = commands.add_parser("fetch", help="copy/download the manifest files into the cache, verified")
    fetch_cmd.add_argument(
        "--source", help=f"directory or http/https/file base URL (default: ${SOURCE_ENV}, else the pinned URLs)"
    )
    fetch_cmd.add_argument("--quiet", action="store_true", help="no progress bar")
    verify_cmd = commands.add_parser("verify", help="check the cached files against the manifest")
    for command in (fetch_cmd, verify_cmd):
        command.add_argument("--dest", help=f"cache directory (default: ${CACHE_ENV}, else ~/.cache/cg/data)")
        command.add_argument("--include-large", action="store_true", help="also the large per-image feature files")
    return parser


if __name__ == "__main__":
    sys.exit(main())
