#!/usr/bin/env bash
# Install Debian's chromium, the headless browser of the visualisation tests (tests/test_viz_browser.py).
# Idempotent: does nothing when /usr/bin/chromium exists. CI runs it as root with no TTY. Where it cannot
# install (not root and no passwordless sudo, no apt-get, or apt-get fails outside CI) it says why and
# exits 0, and the browser tests skip with that reason; under CI (CI set) a failed install is an error.
set -euo pipefail
if [ -x /usr/bin/chromium ]; then
    exit 0
fi
cannot() {
    echo "[dexmanip] cannot install chromium: $1; the browser tests will be skipped" >&2
    if [ -n "${CI:-}" ]; then exit 1; fi
    exit 0
}
command -v apt-get >/dev/null 2>&1 || cannot "apt-get not found"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
        SUDO="sudo -n"
    else
        cannot "not root and no passwordless sudo"
    fi
fi
echo "[dexmanip] installing chromium with apt-get (for the browser tests) ..." >&2
export DEBIAN_FRONTEND=noninteractive
LOG="$(mktemp -t dexmanip-apt.XXXXXX)"
# --no-install-recommends: headless rendering needs none of chromium's recommends (upower, udev, Mesa
# drivers, ...); WebGL runs on the SwiftShader library that the chromium package ships.
if ! { $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update \
       && $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends chromium; } \
       >"$LOG" 2>&1 </dev/null; then
    tail -n 30 "$LOG" >&2
    cannot "apt-get failed (full log: $LOG)"
fi
rm -f "$LOG"
[ -x /usr/bin/chromium ] || cannot "apt-get succeeded but /usr/bin/chromium is missing"
echo "[dexmanip] chromium installed: $(/usr/bin/chromium --version 2>/dev/null || echo '?')" >&2
