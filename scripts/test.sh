#!/usr/bin/env bash
# Build (or reuse) the environment and run the test suite from the repository root. Extra arguments go to pytest.
set -euo pipefail
source "$(dirname "$0")/env.sh"
cd "$(dirname "$0")/.."
python -m pytest "$@"
