#!/usr/bin/env bash
# The rllib tests (pytest marker `rllib`) in a virtual environment of their own: rllib pins versions
# that the dev environment cannot share. Usage: scripts/test_rllib.sh [venv folder, default .venv-rllib]
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${1:-.venv-rllib}"
start=$(date +%s)
python3 -m venv "$venv"
# shellcheck disable=SC1091
source "$venv/bin/activate"
python -m pip install --quiet --upgrade pip
# The CPU build of torch first; the constraint keeps it when a dependency asks for another.
python -m pip install --quiet torch==2.13.0
python -m pip install --quiet -c constraints/cpu-torch.txt -e ".[rllib]" "pytest>=7"
installed=$(date +%s)
python -m pip list 2>/dev/null | grep -iE "^(torch|numpy|gymnasium|pettingzoo|supersuit|ray|agilerl) " || true
python -m pytest -m rllib -p no:cacheprovider tests/test_rllib.py
echo "install $((installed - start)) s, tests $(($(date +%s) - installed)) s"
