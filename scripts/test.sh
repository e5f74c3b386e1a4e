#!/usr/bin/env bash
# Build (or reuse) the environment and run the test suite. Extra arguments go to pytest.
source "$(dirname "$0")/env.sh"
python -m pytest "$@"
