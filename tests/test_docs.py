"""The API reference builds from the docstrings without warnings (mkdocs --strict)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_api_reference_builds_without_warnings(tmp_path):
    site = tmp_path / "site"
    res = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "build_docs.py"), "--site-dir", str(site)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert "WARNING" not in res.stderr
    page = (site / "api" / "manipulability" / "index.html").read_text()
    assert "assemble" in page and "constraint_cost" in page  # the one assembly is documented
    assert (site / "api" / "hand" / "index.html").read_text().count("CouplingMap") >= 1
