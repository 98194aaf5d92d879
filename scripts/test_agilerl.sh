#!/usr/bin/env bash
# The agilerl tests (pytest marker `agilerl`) in a virtual environment of their own: agilerl pins versions
# that the dev environment cannot share. Usage: scripts/test_agilerl.sh [venv folder, default .venv-agilerl]
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${1:-.venv-agilerl}"
start=$(date +%s)
python3 -m venv "$venv"
# shellcheck disable=SC1091
source "$venv/bin/activate"
python -m pip install --quiet --upgrade pip
# The CPU build of torch first; the constraint keeps it when a dependency asks for another.
python -m pip install --quiet torch==2.13.0
python -m pip install --quiet -c constraints/cpu-torch.txt -e ".[agilerl]" "pytest>=7"
installed=$(date +%s)
python -m pip list 2>/dev/null | grep -iE "^(torch|numpy|gymnasium|pettingzoo|supersuit|ray|agilerl) " || true
python -m pytest -m agilerl -p no:cacheprovider tests/test_agilerl.py
echo "install $((installed - start)) s, tests $(($(date +%s) - installed)) s"
