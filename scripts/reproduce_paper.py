"""Reproduce the seed paper's S1/S2 table: Markdown to stdout, JSON to a file (default out/reproduction.json).

Usage: python scripts/reproduce_paper.py [--json-out PATH]   (same as `dexmanip reproduce`)
"""

from __future__ import annotations

import argparse

from dexmanip.reproduce import reproduce_paper


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json-out", default="out/reproduction.json", help="where to write the JSON table")
    args = parser.parse_args()
    report = reproduce_paper()
    print(report.markdown())
    report.write_json(args.json_out)
    print(f"\nJSON written to {args.json_out}")


if __name__ == "__main__":
    main()
