#!/usr/bin/env bash
# The tests of one library whose pins the dev environment cannot share (pytest marker <library>,
# tests/test_<library>.py), in a virtual environment of their own with the extra of that name.
# Usage: scripts/test_in_own_venv.sh <rllib|agilerl> [venv folder, default .venv-<library>]
set -euo pipefail
cd "$(dirname "$0")/.."
library="${1:?usage: scripts/test_in_own_venv.sh <rllib|agilerl> [venv folder]}"
case "$library" in
  rllib | agilerl) ;;
  *) echo "unknown library '$library': expected rllib or agilerl" >&2; exit 2 ;;
esac
venv="${2:-.venv-$library}"
start=$(date +%s)
python3 -m venv "$venv"
# shellcheck disable=SC1091
source "$venv/bin/activate"
python -m pip install --quiet --upgrade pip
# The CPU build of torch first; the constraint keeps it when a dependency asks for another.
python -m pip install --quiet torch==2.13.0
python -m pip install --quiet -c constraints/cpu-torch.txt -e ".[$library]" "pytest>=7"
installed=$(date +%s)
python -m pip list 2>/dev/null | grep -iE "^(torch|numpy|gymnasium|pettingzoo|supersuit|ray|agilerl) " || true
python -m pytest -m "$library" -p no:cacheprovider "tests/test_$library.py"
echo "install $((installed - start)) s, tests $(($(date +%s) - installed)) s"
