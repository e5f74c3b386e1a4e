# Sourced by the other scripts: find or build the virtual environment for this checkout's dependencies.
# The environment is keyed by a hash of pyproject.toml, so every checkout with the same dependencies
# (CI's fresh clones included) reuses one ~6 GB install instead of rebuilding it.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
deps_hash=$(sha256sum pyproject.toml | cut -c1-16)
CG_VENV=${CG_VENV:-$HOME/.cache/cg/venvs/$deps_hash}
if [ ! -f "$CG_VENV/.complete" ]; then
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
fi
export PATH="$CG_VENV/bin:$PATH"
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"
