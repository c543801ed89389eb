"""Command-line errors: every bad option, value or argument is one line naming the command, exit code 2."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from click.testing import CliRunner
from conftest import S1_FILE

from dexmanip.cli import cli

S1 = str(S1_FILE)
SRC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")


@pytest.mark.parametrize(
    ("args", "command", "words"),
    [
        (["analyze", S1, "--no-such-option"], "dexmanip analyze", "No such option '--no-such-option'"),
        (["analyze", S1, "--format", "xlsx"], "dexmanip analyze", "Invalid value for '--format': 'xlsx' is not one of"),
        (["metric"], "dexmanip metric", "Missing argument 'GRASP_FILE'"),
        (["metric", S1, "--task-direction", "1", "x", "0"], "dexmanip metric", "'x' is not a valid float"),
        (["sweep", "s.yaml", "--table", "xlsx"], "dexmanip sweep", "Invalid value for '--table'"),
        (["sweep", "s.yaml", "--workers", "many"], "dexmanip sweep", "'many' is not a valid integer"),
        (["plot", S1, "-o", "x.png", "--step"], "dexmanip plot", "Option '--step' requires an argument"),
        (["plot-study", "missing-folder", "-o", "x.png"], "dexmanip plot-study", "'missing-folder' does not exist"),
        (["--max-joints", "0", "info", "three_finger"], "dexmanip", "Invalid value for '--max-joints'"),
        (["no-such-command"], "dexmanip", "No such command 'no-such-command'"),
    ],
)
def test_usage_errors_are_one_line_naming_the_command(tmp_path, monkeypatch, args, command, words):
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, args, prog_name="dexmanip")
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"{command}: error: ") and words in lines[0], lines[0]
    assert lines[0].endswith(f"(see '{command} --help')")
    assert "Usage:" not in res.output and "Try '" not in res.output
    assert list(tmp_path.iterdir()) == []


def test_an_error_raised_while_a_command_parses_its_flags_is_one_line(tmp_path):
    res = CliRunner().invoke(cli, ["info", "three_finger", "--arg", "no_equals_sign"], prog_name="dexmanip")
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dexmanip info: error: ") and "NAME=VALUE" in lines[0]


def test_help_and_the_bare_command_still_print_the_usage():
    assert "Usage: dexmanip analyze" in CliRunner().invoke(cli, ["analyze", "--help"], prog_name="dexmanip").output
    bare = CliRunner().invoke(cli, [], prog_name="dexmanip")
    assert "Usage: dexmanip" in bare.output and "Commands:" in bare.output


def test_the_installed_entry_point_prints_one_line():
    code = "import sys; from dexmanip.cli import main; sys.argv[0] = 'dexmanip'; main()"
    res = subprocess.run(
        [sys.executable, "-c", code, "compare", "--format", "yaml", "x.yaml"],
        env={**os.environ, "PYTHONPATH": SRC},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.splitlines() == [
        "dexmanip compare: error: Invalid value for '--format': 'yaml' is not one of 'table', 'markdown', 'csv', "
        "'json'. (see 'dexmanip compare --help')"
    ]
