#!/usr/bin/env bash
# Set up redgraf-env: torch 2.13.0 (CPU wheel) first unless a torch is already there, then the project.
#   bash scripts/setup.sh        ./.venv      with the test extra
#   bash scripts/setup.sh docs   ./.venv      with the test and docs extras (mkdocs-material, mkdocstrings)
#   bash scripts/setup.sh ray    ./.venv-ray  with the test and ray extras (ray[rllib] pins gymnasium 1.2.2)
# Idempotent and quiet: a second run with an unchanged pyproject.toml checks the install and returns.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ "${1:-}" = "ray" ]; then venv=.venv-ray extras="test,ray" check="import redgraf_env, ray.rllib, ray.tune"
elif [ "${1:-}" = "docs" ]; then venv=.venv extras="test,docs" check="import redgraf_env, pytest, ruff, mkdocstrings"
else venv=.venv extras="test" check="import redgraf_env, pytest, ruff"; fi
[ -x $venv/bin/python ] || "$PY" -m venv $venv
stamp=$venv/.redgraf-setup
hash=$(sha256sum pyproject.toml | cut -d' ' -f1)
have=$(cat "$stamp" 2>/dev/null || true)  # "<pyproject hash> <extras installed>"
fresh=1; [ "${have%% *}" = "$hash" ] || fresh=0
for e in ${extras//,/ }; do [[ ",${have#* }," == *",$e,"* ]] || fresh=0; done
if [ $fresh = 1 ] && $venv/bin/python -c "$check" 2>/dev/null; then
  exit 0
fi
$venv/bin/python -m pip install -q --upgrade pip
$venv/bin/python -c "import torch" 2>/dev/null || $venv/bin/python -m pip install -q torch==2.13.0
$venv/bin/python -m pip install -q -e ".[$extras]"
echo "$hash $extras" > "$stamp"
