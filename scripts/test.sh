#!/usr/bin/env bash
# Run the project's checks: ruff (lint + format), mypy on src/, and the test suite.
set -euo pipefail
source "$(dirname "$0")/_venv.sh"
cd "$ROOT"
echo "== ruff check"; ruff check src tests scripts
echo "== ruff format --check"; ruff format --check src tests scripts
echo "== mypy"; mypy
echo "== browser"; bash "$ROOT/scripts/install_browser.sh"  # headless Chromium for tests/test_viz_browser.py
echo "== pytest"; python -m pytest -q "$@"
