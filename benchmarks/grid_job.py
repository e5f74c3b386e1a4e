"""Where a job of the ``+ablation=full`` grid spends its time, in seconds per job.

Runs a slice of the full grid as one in-process multirun with Hydra's basic launcher and one torch
thread, which is what each worker of ``hydra/launcher=parallel`` does with its share of the 540 jobs
(the slice keeps the preset's settings; the command line narrows its axes, by default to the 18
``sampling x model`` jobs of ``loss=clipgraphs edges=paper``). joblib's transport of each job to a
worker is timed apart: the pickling of its arguments. The first job runs untimed before, as a worker
pays imports and first-call setup once. The phases are timed by wrapping the functions that do them
(nested phases are indented; "rest" is a phase's time outside its listed children; the MLflow rows are
calls made from within other phases too, so no "rest" counts them).

    python benchmarks/grid_job.py                                    # 18 jobs, a scratch MLflow store
    python benchmarks/grid_job.py loss=infonce edges=binary,paper    # another slice
    python benchmarks/grid_job.py --profile 25                       # plus cProfile's top 25 by own time
"""
from __future__ import annotations

import argparse
import cProfile
import functools
import importlib
import os
import pickle
import pstats
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

CONF = Path(__file__).resolve().parents[1] / "conf"
os.environ.setdefault("OMP_NUM_THREADS", "1")  # as joblib caps each of 2 workers on 2 cores

TASK = "task: cg.run.run"
# (depth, label, module, attribute): the attribute is wrapped where callers look it up
PHASES = [
    (0, "compose the job's config (Hydra; the sweeper's check and the launcher's)", "hydra._internal.config_loader_impl",
     "ConfigLoaderImpl.load_sweep_config"),
    (0, "run_job (Hydra: .hydra/ files, logging, the task)", "hydra._internal.core_plugins.basic_launcher", "run_job"),
    (1, TASK, "cg.run", "run"),
    (2, "validate the config", "cg.config.validation", "validate"),
    (2, "MLflow: open the store", "cg.tracking.mlflow_run", "open_store"),
    (2, "MLflow: git commit (subprocess; a multirun's jobs take the parent's)", "cg.tracking.mlflow_run", "git_commit"),
    (2, "MLflow: create the run", "mlflow.tracking.client", "MlflowClient.create_run"),
    (2, "MLflow: log params", "cg.tracking.mlflow_run", "Tracker.log_params"),
    (2, "MLflow: log tags", "cg.tracking.mlflow_run", "Tracker.set_tags"),
    (2, "MLflow: log text artifacts", "cg.tracking.mlflow_run", "Tracker.log_text"),
    (2, "MLflow: log artifact folders", "cg.tracking.mlflow_run", "Tracker.log_dir"),
    (2, "MLflow: flush metrics", "cg.tracking.mlflow_run", "Tracker.flush"),
    (2, "MLflow: end the run", "mlflow.tracking.client", "MlflowClient.set_terminated"),
    (2, "features + split", "cg.train.pipeline", "setup"),
    (2, "graph", "cg.train.pipeline", "make_graph"),
    (2, "annotation agreement", "cg.train.pipeline", "annotation_agreement"),
    (2, "model", "cg.train.trainer", "make_model"),
    (2, "fit", "cg.train.trainer", "fit"),
    (3, "training steps", "cg.train.loop", "train_step"),
    (3, "validation (and the test queries)", "cg.train.trainer", "affinities"),
    (2, "checkpoint, predictor, affinities", "cg.train.pipeline", "log_training_artifacts"),
]


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*", default=["loss=clipgraphs", "edges=paper"],
                        help="Hydra overrides narrowing the grid (default: loss=clipgraphs edges=paper)")
    parser.add_argument("--profile", type=int, default=0, metavar="N", help="also print cProfile's top N by own time")
    return parser.parse_args(argv)


def multirun(overrides: Sequence[str], out: Path) -> None:
    """``python -m cg.run -m +ablation=full train.progress=false OVERRIDES`` with the basic launcher, in-process."""
    import hydra

    from cg.run import run

    # cg.run.main's config path is relative to its file, which Hydra resolves only for ``python -m cg.run``
    main = hydra.main(config_path=str(CONF), config_name="config", version_base="1.3")(lambda cfg: run(cfg))
    argv = ["cg.run", "-m", "+ablation=full", "train.progress=false", f"hydra.sweep.dir={out}",
            "hydra/launcher=basic", *overrides]
    saved, sys.argv = sys.argv, argv
    try:
        main()
    finally:
        sys.argv = saved


def timed_phases() -> dict[str, list[float]]:
    """Wrap every phase's function so each call adds its seconds to the returned dict. A phase under the task
    (depth >= 2) counts only calls made inside a task: the sweeper validates each swept value and the
    parent run is created and ended by the same functions, outside every job."""
    seconds: dict[str, list[float]] = defaultdict(list)
    tasks = [0]  # how many task calls are running
    for depth, label, module_name, attribute in PHASES:
        owner = importlib.import_module(module_name)
        *path, name = attribute.split(".")
        for part in path:
            owner = getattr(owner, part)
        seconds[label] = []
        setattr(owner, name, _timer(getattr(owner, name), seconds[label], tasks, label == TASK, depth >= 2))
    return seconds


def _timer(fn, record: list[float], tasks: list[int], is_task: bool, in_tasks_only: bool):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        counted, start = not in_tasks_only or tasks[0] > 0, time.perf_counter()
        tasks[0] += is_task
        try:
            return fn(*args, **kwargs)
        finally:
            tasks[0] -= is_task
            if counted:
                record.append(time.perf_counter() - start)
    return wrapper


def transport_seconds(repeats: int = 5) -> float:
    """Seconds to pickle and unpickle what joblib sends a worker for each job (Hydra's context, the
    multirun config, the task, Hydra's singletons), as the parallel launcher does."""
    import cloudpickle  # what joblib's loky workers receive their arguments through
    from hydra._internal.callbacks import Callbacks
    from hydra._internal.hydra import Hydra
    from hydra._internal.utils import create_config_search_path
    from hydra.core.singleton import Singleton
    from hydra.types import HydraContext, RunMode

    from cg.run import run

    hydra = Hydra.create_main_hydra2("run", create_config_search_path(str(CONF)))
    cfg = hydra.compose_config("config", ["+ablation=full", "hydra/launcher=parallel"], run_mode=RunMode.MULTIRUN)
    context = HydraContext(config_loader=hydra.config_loader, callbacks=Callbacks(cfg))
    payload = (0, ["loss=clipgraphs"], context, cfg, run, Singleton.get_state())
    start = time.perf_counter()
    for _ in range(repeats):
        pickle.loads(cloudpickle.dumps(payload))
    return (time.perf_counter() - start) / repeats


def report(seconds: dict[str, list[float]], jobs: int) -> None:
    total_of = {label: sum(seconds[label]) for _, label, *_ in PHASES}
    for i, (depth, label, *_) in enumerate(PHASES):
        calls = len(seconds[label])
        print(f"{total_of[label] / jobs:8.4f}  {'  ' * depth}{label} ({calls / jobs:g} calls)")
        children = [c for d, c, *_ in _children(i) if not c.startswith("MLflow")]
        if children:
            rest = total_of[label] - sum(total_of[c] for c in children)
            print(f"{rest / jobs:8.4f}  {'  ' * (depth + 1)}rest")


def _children(index: int):
    depth = PHASES[index][0]
    for entry in PHASES[index + 1:]:
        if entry[0] <= depth:
            return
        if entry[0] == depth + 1:
            yield entry


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="cg-grid-job-") as tmp:
        os.environ.setdefault("MLFLOW_TRACKING_URI", f"sqlite:///{Path(tmp) / 'mlflow.db'}")
        os.chdir(tmp)  # a new sqlite store puts its artifacts in ./mlruns
        multirun(["loss=clipgraphs", "edges=paper", "sampling=room_anchor", "model=gcn"], Path(tmp) / "warm")
        seconds = timed_phases()
        profiler = cProfile.Profile() if args.profile else None
        load = os.getloadavg()
        start = time.perf_counter()
        if profiler:
            profiler.runcall(multirun, args.overrides, Path(tmp) / "grid")
        else:
            multirun(args.overrides, Path(tmp) / "grid")
        wall = time.perf_counter() - start
        jobs = len(seconds[TASK])
        print(f"{jobs} jobs in {wall:.1f} s, {wall / jobs:.3f} s/job, load average before {load[0]:.2f} "
              f"{load[1]:.2f} {load[2]:.2f}, after {' '.join(f'{x:.2f}' for x in os.getloadavg())}"
              f"{' (under cProfile: Python-heavy phases inflated)' if profiler else ''}")
        print("s/job     phase")
        report(seconds, jobs)
        print(f"{transport_seconds():8.4f}  joblib's pickling of one job's arguments (parallel launcher only)")
        if profiler:
            pstats.Stats(profiler).sort_stats("tottime").print_stats(args.profile)


if __name__ == "__main__":
    main()
