"""Issue 14's parity goal, measured: the unseen recipe's mean test mAP over seeds, bf16 against fp32.

Runs ``python -m cg.run -m seed=... train.precision=fp32,bf16`` (the default recipe: text features, the
released GCN, early stopping on the val objects) with the parallel launcher, one torch thread per job as
the main job runs each, into a scratch MLflow store; then prints each seed's test mAP and best epoch in
both precisions, their means and the gap against the goal (0.005).

    python benchmarks/bf16_parity.py                  # seeds 0-4, the issue's five
    python benchmarks/bf16_parity.py --seeds 5,6,7,8,9
    python benchmarks/bf16_parity.py train.epochs=40 train.eval_every=40   # overrides go to every job

Why this is a measurement and not a test: bfloat16 rounding sends each seed's training elsewhere, and early
stopping picks the best of noisy val scores (27 objects), so one seed's test mAP can move by 0.04 when the
stopping epoch does; the mean of five moves by ~0.005 either way by chance (see the README's bfloat16
paragraph). ``tests/train/test_precision.py`` checks what does not hinge on that: 40 epochs, one evaluation.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from mlflow.tracking import MlflowClient

ROOT = Path(__file__).resolve().parents[1]
GOAL = 0.005


def measure(seeds: Sequence[int], overrides: Sequence[str], workdir: Path) -> dict[str, dict[int, tuple[float, float]]]:
    """``{precision: {seed: (test mAP, best epoch)}}`` of one multirun (with ``overrides``) into a store
    under ``workdir``."""
    uri = f"sqlite:///{workdir / 'mlflow.db'}"
    command = [sys.executable, "-m", "cg.run", "-m", f"seed={','.join(map(str, seeds))}",
               "train.precision=fp32,bf16", "train.tsne=false", "train.progress=false", "hydra/launcher=parallel",
               f"hydra.sweep.dir={workdir / 'sweep'}", "tracking.experiment=bf16_parity", *overrides]
    subprocess.run(command, cwd=ROOT, env={**os.environ, "MLFLOW_TRACKING_URI": uri}, check=True,
                   stdout=subprocess.DEVNULL)
    client = MlflowClient(uri)
    experiment = client.get_experiment_by_name("bf16_parity")
    out: dict[str, dict[int, tuple[float, float]]] = {"fp32": {}, "bf16": {}}
    for run in client.search_runs([experiment.experiment_id], "tags.`cg.role` = 'job'"):
        params, metrics = run.data.params, run.data.metrics
        out[params["train.precision"]][int(params["seed"])] = (metrics["test_mAP"], metrics["best_epoch"])
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=lambda v: [int(s) for s in v.split(",")], default=[0, 1, 2, 3, 4],
                        help="comma-separated (default 0,1,2,3,4)")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides for every job")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        found = measure(args.seeds, args.overrides, Path(tmp))
    print("seed   fp32 mAP (epoch)   bf16 mAP (epoch)   bf16 - fp32")
    for seed in args.seeds:
        (m32, e32), (m16, e16) = found["fp32"][seed], found["bf16"][seed]
        print(f"{seed:>4}   {m32:.4f} {f'({e32:.0f})':>5}     {m16:.4f} {f'({e16:.0f})':>5}     {m16 - m32:+.4f}")
    means = {p: sum(found[p][s][0] for s in args.seeds) / len(args.seeds) for p in ("fp32", "bf16")}
    gap = means["bf16"] - means["fp32"]
    verdict = "met" if abs(gap) <= GOAL else f"NOT met, by {abs(gap) - GOAL:.4f}"
    print(f"mean   {means['fp32']:.4f}             {means['bf16']:.4f}             {gap:+.4f} "
          f"(goal |gap| <= {GOAL}: {verdict})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
