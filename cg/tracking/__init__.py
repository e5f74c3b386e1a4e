"""MLflow: the one place that opens, fills and closes runs."""
from cg.tracking.mlflow_run import PARENT_RUN_ENV, RunContext, RunStopped, Tracker, tracked_run

__all__ = ["PARENT_RUN_ENV", "RunContext", "RunStopped", "Tracker", "tracked_run"]
