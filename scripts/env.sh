# The project's environment in this shell: `source scripts/env.sh` (the other scripts do the same).
# Finds or builds the virtual environment for this checkout's dependencies, then puts it first on PATH and the
# checkout on PYTHONPATH. The environment is keyed by a hash of pyproject.toml, so every checkout with the same
# dependencies (CI's fresh clones included) reuses one ~6 GB install instead of rebuilding it.
# It leaves the caller's shell options and working directory as they were: the build runs in a subshell.
cg_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
CG_VENV=${CG_VENV:-$HOME/.cache/cg/venvs/$(sha256sum "$cg_root/pyproject.toml" | cut -c1-16)}
if [ ! -f "$CG_VENV/.complete" ]; then
  (
    set -euo pipefail
    cd "$cg_root"
    echo "building the environment in $CG_VENV (about 2 minutes)"
    rm -rf "$CG_VENV"
    python3.11 -m venv "$CG_VENV"
    "$CG_VENV/bin/pip" install -q --upgrade pip 2> >(grep -v "is ignored: it is neither" >&2)
    # dependencies only: the code runs from this checkout (python -m from the repo root)
    "$CG_VENV/bin/python" - <<'PY' > "$CG_VENV/requirements.txt"
import tomllib
project = tomllib.load(open("pyproject.toml", "rb"))["project"]
print("\n".join(project["dependencies"] + project["optional-dependencies"]["dev"]))
PY
    "$CG_VENV/bin/pip" install -q -r "$CG_VENV/requirements.txt" 2> >(grep -v "is ignored: it is neither" >&2)
    touch "$CG_VENV/.complete"
  ) || return 1 2>/dev/null || exit 1
fi
export CG_VENV
export PATH="$CG_VENV/bin:$PATH"
export PYTHONPATH="$cg_root${PYTHONPATH:+:$PYTHONPATH}"
unset cg_root
