#!/usr/bin/env bash
# The AgileRL tests in a venv of their own. Usage: scripts/test_agilerl.sh [venv folder, default .venv-agilerl]
exec "$(dirname "$0")/test_in_own_venv.sh" agilerl "$@"
