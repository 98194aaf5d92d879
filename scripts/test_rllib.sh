#!/usr/bin/env bash
# The RLlib tests in a venv of their own. Usage: scripts/test_rllib.sh [venv folder, default .venv-rllib]
exec "$(dirname "$0")/test_in_own_venv.sh" rllib "$@"
