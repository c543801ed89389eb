# Sourced by demo.sh and test.sh: create .venv and install the project when missing or out of date.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
STAMP="$VENV/.dexmanip-install-stamp"
WANT="$(cat "$ROOT/pyproject.toml" | sha256sum | cut -d' ' -f1)"
if [ ! -x "$VENV/bin/python" ] || [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$WANT" ]; then
    echo "[dexmanip] setting up $VENV (first run or pyproject.toml changed) ..." >&2
    [ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
    LOG="$VENV/install.log"
    if ! { "$VENV/bin/python" -m pip install --upgrade pip \
           && "$VENV/bin/python" -m pip install -e "$ROOT[test]"; } >"$LOG" 2>&1; then
        grep -v "^WARNING: Location" "$LOG" | tail -n 30 >&2
        echo "[dexmanip] installation failed; full log: $LOG" >&2
        exit 1
    fi
    echo "$WANT" > "$STAMP"
fi
PY="$VENV/bin/python"
export PATH="$VENV/bin:$PATH"
export MPLBACKEND=Agg
# Byte-compile the package (an editable install): Python reads the cached bytecode even where the
# environment says PYTHONDONTWRITEBYTECODE (then every run would compile dexmanip's sources again, ~65 ms).
"$PY" -m compileall -q "$ROOT/src/dexmanip" >/dev/null 2>&1 || true
