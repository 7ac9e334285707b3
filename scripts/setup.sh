#!/usr/bin/env bash
# Set up redgraf-env: torch 2.13.0 (CPU wheel) first unless a torch is already there, then the project.
#   bash scripts/setup.sh        ./.venv      with the test extra
#   bash scripts/setup.sh ray    ./.venv-ray  with the test and ray extras (ray[rllib] pins gymnasium 1.2.2)
# Idempotent and quiet: a second run with an unchanged pyproject.toml checks the install and returns.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ "${1:-}" = "ray" ]; then venv=.venv-ray extras="test,ray" check="import redgraf_env, ray.rllib, ray.tune"
else venv=.venv extras="test" check="import redgraf_env, pytest, ruff"; fi
[ -x $venv/bin/python ] || "$PY" -m venv $venv
stamp=$venv/.redgraf-setup
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && $venv/bin/python -c "$check" 2>/dev/null; then
  exit 0
fi
$venv/bin/python -m pip install -q --upgrade pip
$venv/bin/python -c "import torch" 2>/dev/null || $venv/bin/python -m pip install -q torch==2.13.0
$venv/bin/python -m pip install -q -e ".[$extras]"
echo "$want" > "$stamp"
