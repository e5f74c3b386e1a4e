"""``python -m cg.sweep FILE [--n-trials N] [--storage URL] [--study-name NAME] [overrides ...]``.

Runs (or resumes, or joins) the study of a search-space file until it holds N finished + pruned trials,
then prints the best value and, last, the path of the best trial's config.
"""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from cg.errors import CommandLine, reported


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = CommandLine(prog="python -m cg.sweep", description=__doc__.splitlines()[0])
    parser.add_argument("spec", type=Path, help="search-space file, e.g. sweeps/temperature_k.yaml")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides applied to every trial")
    parser.add_argument("--n-trials", type=int, help="total finished + pruned trials (default: the file's)")
    parser.add_argument("--storage", help="Optuna storage URL shared by workers (default: sqlite in --dir)")
    parser.add_argument("--study-name", help="default: the file's name")
    parser.add_argument("--dir", type=Path, help="study folder: storage, trial outputs (default: outputs/sweeps/NAME)")
    parser.add_argument("--export", action="store_true",
                        help="also write the best config to conf/experiment/best_NAME.yaml (a tracked file)")
    return parser.parse_intermixed_args(argv)  # overrides may come before or after the options


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.n_trials is not None and args.n_trials < 0:
        print(f"error: --n-trials {args.n_trials}: expected >= 0", file=sys.stderr)
        return 2
    # imported after the arguments: the study's modules load torch, MLflow and Optuna (~4 s), which --help
    # and a bad argument do not need
    import optuna

    from cg.sweep.spec import load_spec
    from cg.sweep.study import SweepOptions, run_study

    optuna.logging.set_verbosity(optuna.logging.WARNING)  # one progress line per trial is printed instead
    options = SweepOptions(args.n_trials, args.storage, args.study_name, tuple(args.overrides), args.dir, args.export)
    with reported(logging.getLogger("optuna.study._optimize")):  # its warnings of a trial Ctrl-C stopped
        result = run_study(load_spec(args.spec), options)
    if result.best is None:
        print(f"no finished trial in study {result.study.study_name} yet")
        return 0
    chosen = " ".join(f"{key}={value}" for key, value in result.best.params.items())
    print(f"best {load_spec(args.spec).objective} {result.best.value:.4f} (trial {result.best.number}: {chosen})")
    print(result.best_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
