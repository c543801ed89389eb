#!/usr/bin/env bash
# The main job on the built-in three-finger hand.
set -euo pipefail
source "$(dirname "$0")/_venv.sh"
cd "$ROOT"
python scripts/demo.py "$@"
