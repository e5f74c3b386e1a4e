#!/usr/bin/env bash
# An MLflow tracking server that comes up on a small machine, artifacts served through it:
#   bash scripts/tracking_server.sh [mlflow server options]     (later options win over these defaults)
# One uvicorn worker: with MLflow's default of 4, on 2 busy cores the workers missed uvicorn's 5 s health
# check and were restarted in a loop; with more (--workers N) the check waits 120 s. Off: telemetry, and
# the server's job runner (GenAI scorer jobs, ~9 more Python processes that cg never uses).
# Relative paths are taken from the folder it is started in.
here=$PWD
source "$(dirname "$0")/env.sh"
cd "$here"
export MLFLOW_DISABLE_TELEMETRY=true MLFLOW_SERVER_ENABLE_JOB_EXECUTION=false
exec mlflow server --host 127.0.0.1 --port 5000 --workers 1 --uvicorn-opts "--timeout-worker-healthcheck 120" \
  --backend-store-uri sqlite:///mlflow.db --artifacts-destination mlartifacts "$@"
