"""The README's code blocks work when pasted as they are: every ``python`` block, and every ``dexmanip``
command of its ``bash`` blocks (the live viewer excepted: it waits for Ctrl-C)."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
BLOCKS = re.findall(r"```(\w+)\n(.*?)```", README, flags=re.S)


PLACEHOLDER = re.compile(r"\b[A-Z][A-Z_]+\b|[\[\]|]|\.\.\.")  # GRASP.yaml, X Y Z, [--opt], a|b


def _commands() -> list[str]:
    """Commands of the bash blocks, and inline `dexmanip ...` spans that are complete commands."""
    lines = [ln.strip() for lang, body in BLOCKS if lang == "bash" for ln in body.splitlines()]
    lines += re.findall(r"`(dexmanip [^`]+)`", README)
    out = []
    for line in lines:
        if not line.startswith("dexmanip ") or PLACEHOLDER.search(line.split("#")[0]) or line in out:
            continue
        argv = shlex.split(line, comments=True)
        if not any(a.startswith(("models/", "out/")) for a in argv) and argv[1:] != ["reproduce"]:
            continue  # "`dexmanip view -o page.html`" in prose: a command's shape, not a command to paste
        if argv[1] == "view" and not ({"-o", "--output", "--html"} & set(argv)):
            continue  # the live viewer serves until Ctrl-C
        out.append(line)
    return out


def test_readme_has_python_blocks_and_commands():
    assert sum(lang == "python" for lang, _ in BLOCKS) >= 4
    assert len(_commands()) >= 8


def test_python_blocks_run_in_order(monkeypatch):
    monkeypatch.chdir(ROOT)
    namespace: dict[str, object] = {"__name__": "readme"}
    for lang, body in BLOCKS:
        if lang == "python":
            exec(compile(body, "README.md", "exec"), namespace)  # the README's own code
    import dexmanip

    result = namespace["result"]
    assert isinstance(result, dexmanip.GraspAnalysis)
    assert abs(result.velocity.extrema.max - 2.0080e-4) < 1e-8  # paper-notes E7: 2.0080e-4 m^2
    assert namespace["ranking"].best.name == "paper_s1"


def test_commands_run_in_order(tmp_path):
    """Each command, in README order, in one folder (later commands read what earlier ones wrote)."""
    (tmp_path / "models").symlink_to(ROOT / "models")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    for line in _commands():
        argv = shlex.split(line, comments=True)
        res = subprocess.run(
            [sys.executable, "-m", "dexmanip.cli", *argv[1:]],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=300,
            env=env,
        )
        assert res.returncode == 0, f"{line}\n{res.stdout[-2000:]}\n{res.stderr[-2000:]}"
        assert res.stdout.strip() or res.stderr.strip(), line
    assert (tmp_path / "out" / "shadow_tripod.yaml").is_file()
    assert (tmp_path / "out" / "sweeps" / "paper_s1_contacts" / "candidates.parquet").is_file()
