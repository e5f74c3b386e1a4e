#!/usr/bin/env bash
# Mutation testing of the core modules (not in CI: it takes hours for every mutant; see README "Mutation testing").
# Installs coverage and pytest-cov on first use into CG_MUTATION_TOOLS (outside the project's environment),
# then runs scripts/mutation.py at low priority. Arguments go to it: --modules, --sample N, --seed S, --list.
source "$(dirname "$0")/env.sh"
export CG_MUTATION_TOOLS=${CG_MUTATION_TOOLS:-${TMPDIR:-/tmp}/cg-mutation-tools}
if [ ! -f "$CG_MUTATION_TOOLS/.complete" ]; then
  python -m pip install -q --target "$CG_MUTATION_TOOLS" "coverage>=7.10" 2> >(grep -v "is ignored: it is neither" >&2)
  python -m pip install -q --no-deps --target "$CG_MUTATION_TOOLS" "pytest-cov>=6" 2> >(grep -v "is ignored: it is neither" >&2)
  touch "$CG_MUTATION_TOOLS/.complete"
fi
export PYTHONPATH="$PYTHONPATH:$CG_MUTATION_TOOLS"
exec nice -n 10 python scripts/mutation.py "$@"
