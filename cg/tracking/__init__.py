"""MLflow: the one place that opens, fills and closes runs (``cg.tracking.mlflow_run``), and what the
report reads back. The package imports nothing itself, so that the report never pays for torch."""
