"""Whether two MLflow stores hold the same results, bit for bit, for the jobs they have in common.

For checking that a change to the harness's speed left results alone: run the same multirun (e.g. a
slice of ``+ablation=full``) with the old and the new code into two stores, then

    python benchmarks/same_metrics.py sqlite:///old.db sqlite:///new.db

Jobs (runs tagged ``cg.role=job``) are matched by their config-group choices and seed (the params named
after each group); every metric's whole history (per-epoch ``train_loss`` and ``val_mAP`` included) must
be equal. Prints one line per differing job and a summary, then for each final value (a metric's last
step) how many matched jobs differ in it and by how much at most, which says whether a change that moves
rounding (another summation order) moved results; exits 1 if any matched job differs or nothing matched.
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from mlflow.tracking import MlflowClient

KEY_PARAMS = ("method", "encoder", "arch", "features", "protocol", "edges", "model", "loss", "sampling", "inference",
              "seed")


def jobs(uri: str, experiment: str) -> dict[tuple, dict[str, list[tuple[int, float]]]]:
    """``{choices: {metric: [(step, value), ...]}}`` for the job runs of ``experiment`` in the store ``uri``."""
    client = MlflowClient(uri)
    found = client.get_experiment_by_name(experiment)
    if found is None:
        raise SystemExit(f"{uri}: no experiment {experiment!r}")
    out = {}
    for run in client.search_runs([found.experiment_id], "tags.`cg.role` = 'job'", max_results=50_000):
        key = tuple(run.data.params.get(name) for name in KEY_PARAMS)
        out[key] = {name: sorted((m.step, m.value) for m in client.get_metric_history(run.info.run_id, name))
                    for name in run.data.metrics}
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("first")
    parser.add_argument("second")
    parser.add_argument("--experiment", default="clipgraphs")
    args = parser.parse_args(argv)
    first, second = jobs(args.first, args.experiment), jobs(args.second, args.experiment)
    common = sorted(set(first) & set(second), key=str)
    differ = 0
    final_gaps: dict[str, list[float]] = {}
    for key in common:
        a, b = first[key], second[key]
        names = [n for n in sorted(set(a) | set(b)) if a.get(n) != b.get(n)]
        if names:
            differ += 1
            label = " ".join(f"{n}={v}" for n, v in zip(KEY_PARAMS, key) if v is not None)
            print(f"differs: {label}: {', '.join(names[:5])}{' ...' if len(names) > 5 else ''}")
        for name in sorted(set(a) & set(b)):
            final_gaps.setdefault(name, []).append(abs(a[name][-1][1] - b[name][-1][1]))
    print(f"{len(common)} jobs in both stores ({len(first)} and {len(second)} in each); "
          f"{len(common) - differ} identical, {differ} differ")
    if differ:
        for name, gaps in sorted(final_gaps.items()):
            moved = [g for g in gaps if g]
            by = f", by at most {max(moved):.4g}" if moved else ""
            print(f"  final {name}: {len(moved)} of {len(gaps)} jobs differ{by}")
    return 1 if differ or not common else 0


if __name__ == "__main__":
    sys.exit(main())
