"""The single entry point: ``python -m cg.run [group=option ...]`` runs one configured job and logs it to MLflow.

``python -m cg.run -m method=baseline encoder=vit,rn50`` runs a multirun, one MLflow run per job,
grouped under a parent run.
"""
from __future__ import annotations

import dataclasses
import logging
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from hydra.utils import instantiate
from omegaconf import DictConfig

from cg.config import CONF
from cg.config.values import check_output_folders
from cg.errors import is_user_error, reported

# torch, pandas and MLflow (~3.5 s) are imported once a job runs, so that --help and a bad override answer
# without them
if TYPE_CHECKING:
    from cg.evaluate.results import Evaluation
    from cg.tracking.mlflow_run import RunContext, Tracker

log = logging.getLogger("cg.run")  # not __main__ under python -m


def log_evaluation(tracker: Tracker, evaluation: Evaluation, figures: bool = True, prefix: str = "test") -> None:
    """Final metrics as ``<prefix>_<name>`` and the per-object tables as artifacts; the confusion matrix also as
    an MLflow table (``mlflow ui`` shows it) and, with ``figures``, a heatmap."""
    tracker.log_metrics({f"{prefix}_{k}": v for k, v in evaluation.metrics.items()})
    tracker.log_text(evaluation.ranked, f"{prefix}_ranked_rooms.txt")
    tracker.log_table(evaluation.per_object, f"{prefix}_per_object.csv")
    confusion = evaluation.confusion.rename_axis("true room")
    tracker.log_table(confusion, f"{prefix}_confusion.csv", index=True)
    tracker.client.log_table(tracker.run_id, confusion.reset_index(), f"{prefix}_confusion.json")
    if figures:
        from cg.evaluate.figures import confusion_figure  # matplotlib (~0.5 s): only for a run that draws

        tracker.log_figure(confusion_figure(confusion, f"{prefix}: true room vs top-1 room"), f"{prefix}_confusion.png")
    if evaluation.notes:
        tracker.log_text("\n".join(evaluation.notes) + "\n", f"{prefix}_notes.txt")


def run(cfg: DictConfig, context: RunContext | None = None) -> float:
    """Run ``cfg.method`` inside a tracked MLflow run; returns the test mAP (reported, never selected on:
    ``cg.sweep`` optimises ``best_val_mAP``, seen through ``context.on_metrics``)."""
    from cg.config.validation import validate  # noqa: PLC0415

    validate(cfg)  # before MLflow is imported: a bad value answers ~3 s sooner
    from cg.tracking.callbacks import JOB_TAG  # noqa: PLC0415
    from cg.tracking.mlflow_run import RunContext, tracked_run  # noqa: PLC0415
    from cg.train.memory import keep_freed_memory  # noqa: PLC0415
    from cg.train.precision import precision_note  # noqa: PLC0415

    keep_freed_memory()

    if note := precision_note(cfg.train.precision):
        log.warning(note)
    job = instantiate(cfg.method.prepare)(cfg)  # reads the data and builds the model: a bad value fails here
    hydra_cfg = HydraConfig.get()
    choices = {k: v for k, v in hydra_cfg.runtime.choices.items() if not k.startswith("hydra") and v is not None}
    command = " ".join(["python -m cg.run", *hydra_cfg.overrides.task])
    hydra_dir = Path(hydra_cfg.runtime.output_dir) / hydra_cfg.output_subdir if hydra_cfg.output_subdir else None
    if hydra_cfg.mode == RunMode.MULTIRUN:  # the parent run names failed jobs by number
        context = context or RunContext()
        context = dataclasses.replace(context, tags={JOB_TAG: str(hydra_cfg.job.num), **context.tags})
    with tracked_run(cfg, choices, command, hydra_dir, context) as tracker:
        evaluation = job(tracker)
        log_evaluation(tracker, evaluation, cfg.tracking.figures)
    log.info(result_line(tracker, evaluation.metrics, cfg.tracking.uri))
    return evaluation.metrics["mAP"]


def result_line(tracker: Tracker, metrics: dict[str, float], uri: str) -> str:
    """What a finished job says: its run, its test numbers, and where to look (the run's page in the UI; the
    query keeps MLflow 3 from opening a training run in its GenAI view)."""
    from cg.tracking.store import shown  # noqa: PLC0415

    hits = "/".join(f"{metrics[f'hit{k}']:.3f}" for k in (1, 3, 5))
    return (f"run {tracker.name} {tracker.run_id}: test mAP {metrics['mAP']:.4f}, Hit@1/3/5 {hits} "
            f"({int(metrics['n_objects'])} objects); mlflow ui --backend-store-uri {shown(uri)}, then "
            f"#/experiments/{tracker.experiment_id}/runs/{tracker.run_id}?workflowType=machine_learning")


@hydra.main(config_path=str(CONF), config_name="config", version_base="1.3")  # absolute: callable from anywhere
def main(cfg: DictConfig) -> float | None:
    """One job. Bad input ends a single run in one line (exit 2); in a multirun it fails only its own job,
    which the parent run records, and the multirun goes on."""
    if HydraConfig.get().mode != RunMode.MULTIRUN:
        with reported():
            return run(cfg)
    try:
        return run(cfg)
    except Exception as error:
        if not is_user_error(error):
            raise
        from cg.tracking.callbacks import job_failed  # noqa: PLC0415

        job_failed(HydraConfig.get(), cfg.tracking, error)
        return None


def cli() -> None:
    """``python -m cg.run``: a bad config value or command line ends in one line and exit code 2."""
    os.environ["HYDRA_FULL_ERROR"] = "1"  # errors reach ``reported`` instead of Hydra's own printer
    with reported():
        check_output_folders(sys.argv[1:])
        main()


if __name__ == "__main__":
    cli()
