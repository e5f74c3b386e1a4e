"""Whether two MLflow stores hold the same results, bit for bit, for the jobs they have in common.

For checking that a change to the harness's speed left results alone: run the same multirun (e.g. a
slice of ``+ablation=full``) with the old and the new code into two stores, then

    python benchmarks/same_metrics.py sqlite:///old.db sqlite:///new.db

Jobs (runs tagged ``cg.role=job``) are matched by their config-group choices, the settings sweeps and
ablations vary (selection, labels, folds, T, K, lr) and seed (``KEY_PARAMS``); where one store holds
different results for one such key (runs that differ in another param), the key is reported as ambiguous
and not compared. Every metric's whole history (per-epoch ``train_loss`` and ``val_mAP`` included) must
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
              "selection", "labels", "protocol.split.folds", "protocol.split.fold", "loss.temperature", "sampling.k",
              "train.lr", "seed")


def jobs(uri: str, experiment: str) -> dict[tuple, list[dict[str, list[tuple[int, float]]]]]:
    """``{choices: [{metric: [(step, value), ...]}, ...]}`` for the job runs of ``experiment`` in the store
    ``uri``: the distinct histories of the jobs with those choices (one, unless runs that differ elsewhere,
    e.g. in ``train.lr``, share them)."""
    client = MlflowClient(uri)
    found = client.get_experiment_by_name(experiment)
    if found is None:
        raise SystemExit(f"{uri}: no experiment {experiment!r}")
    out: dict[tuple, list[dict]] = {}
    for run in client.search_runs([found.experiment_id], "tags.`cg.role` = 'job'", max_results=50_000):
        key = tuple(run.data.params.get(name) for name in KEY_PARAMS)
        history = {name: sorted((m.step, m.value) for m in client.get_metric_history(run.info.run_id, name))
                   for name in run.data.metrics}
        if history not in out.setdefault(key, []):
            out[key].append(history)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("first")
    parser.add_argument("second")
    parser.add_argument("--experiment", default="clipgraphs")
    args = parser.parse_args(argv)
    first, second = jobs(args.first, args.experiment), jobs(args.second, args.experiment)
    shared = sorted(set(first) & set(second), key=str)
    common = [key for key in shared if len(first[key]) == len(second[key]) == 1]
    for key in shared:  # which of a store's several results to compare with is not knowable: say so, skip
        if key not in common:
            print(f"ambiguous: {_label(key)}: {len(first[key])} and {len(second[key])} different results with "
                  "these choices (runs that differ in other params); not compared")
    differ = 0
    final_gaps: dict[str, list[float]] = {}
    for key in common:
        (a,), (b,) = first[key], second[key]
        names = [n for n in sorted(set(a) | set(b)) if a.get(n) != b.get(n)]
        if names:
            differ += 1
            print(f"differs: {_label(key)}: {', '.join(names[:5])}{' ...' if len(names) > 5 else ''}")
        for name in sorted(set(a) & set(b)):
            final_gaps.setdefault(name, []).append(abs(a[name][-1][1] - b[name][-1][1]))
    ambiguous = len(shared) - len(common)
    print(f"{len(common)} jobs in both stores ({len(first)} and {len(second)} in each); "
          f"{len(common) - differ} identical, {differ} differ{f', {ambiguous} ambiguous' if ambiguous else ''}")
    if differ:
        for name, gaps in sorted(final_gaps.items()):
            moved = [g for g in gaps if g]
            by = f", by at most {max(moved):.4g}" if moved else ""
            print(f"  final {name}: {len(moved)} of {len(gaps)} jobs differ{by}")
    return 1 if differ or not common else 0


def _label(key: tuple) -> str:
    return " ".join(f"{n}={v}" for n, v in zip(KEY_PARAMS, key) if v is not None)


if __name__ == "__main__":
    sys.exit(main())
