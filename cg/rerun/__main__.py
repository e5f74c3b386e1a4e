"""``python -m cg.rerun``: rerun finished runs of a store, each with its own command, seed and thread count, into
a scratch store, and say which numbers came out the same.

    python -m cg.rerun --page unseen.md            # the runs a report page is built from
    python -m cg.rerun --run RUN_ID [--run ...]    # given runs
    python -m cg.rerun --all --sample 10           # 10 of the store's job runs, drawn with --seed
    python -m cg.rerun --page unseen.md --threads 2 train.precision=bf16   # how far numbers move when...

A run is rebuilt from its ``cg.command`` (the overrides it ran with) on this checkout's ``conf/``; a config
naming a ``_target_`` that no option of ``conf/`` names is refused, and so is one whose params differ from
those the run logged (a recipe edited since: check out the run's commit to rerun it). ``--threads N`` and
extra overrides change every rerun the same way, to measure how far numbers move. Prints one line per run
(exact, or the largest |difference| and its metric), both machines and commits, and exits 1 when any number
differs. Of ``--all`` or ``--page``, a run whose record no longer composes (or is refused) gets a ``refused``
line and the others go on; runs named by ``--run`` are all checked before the first reruns.
"""
from __future__ import annotations

import os
import sys

from cg.errors import CommandLine, UserError, reported


def main(argv: list[str] | None = None) -> int:
    parser = CommandLine(prog="python -m cg.rerun", description=__doc__.splitlines()[0])
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--run", action="append", help="a run id (repeat for more)")
    which.add_argument("--page", help="the runs a report page is built from, e.g. unseen.md")
    which.add_argument("--all", action="store_true", help="every finished job run of the store")
    parser.add_argument("--sample", type=int, help="rerun this many of them, drawn at random with --seed")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tracking-uri", default=os.environ.get("MLFLOW_TRACKING_URI", "sqlite:///mlflow.db"))
    parser.add_argument("--experiment", default="clipgraphs")
    parser.add_argument("--into", help="the scratch store (default: sqlite under outputs/rerun)")
    parser.add_argument("--threads", type=int, help="torch threads of every rerun (default: each run's own)")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides applied to every rerun")
    args = parser.parse_intermixed_args(argv)
    with reported():
        for option, value in (("--sample", args.sample), ("--threads", args.threads)):
            if value is not None and value < 1:
                raise UserError(f"{option} {value}: expected >= 1")
    from cg.rerun.reruns import rerun_all  # torch, MLflow and the job machinery (~4 s): once the arguments are read

    return rerun_all(args)


if __name__ == "__main__":
    sys.exit(main())
