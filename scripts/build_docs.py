"""Build the API reference (mkdocs + mkdocstrings, from the docstrings) into site/ (or --site-dir DIR).

Usage: python scripts/build_docs.py [--site-dir DIR]. Warnings are errors (mkdocs --strict).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--site-dir", default=str(ROOT / "site"))
    args = parser.parse_args()
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file", str(ROOT / "mkdocs.yml")]
    cmd += ["--site-dir", args.site_dir]
    return subprocess.call(cmd, cwd=ROOT)


if __name__ == "__main__":
    raise SystemExit(main())
