"""python -m ber_torchrl.report bitflip|snake <run dirs> [--out DIR]: figures and tables."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPORTS = ("bitflip", "snake")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ber_torchrl.report", description=__doc__)
    parser.add_argument("study", choices=REPORTS)
    parser.add_argument("runs", nargs="+", type=Path, help="run or sweep directories")
    parser.add_argument("--out", type=Path, default=Path("report"), help="output directory")
    args = parser.parse_args(argv)  # before torch loads, so --help answers at once
    from ber_torchrl.report.bitflip import report_bitflip
    from ber_torchrl.report.runs import RunError
    from ber_torchrl.report.snake import report_snake

    report = {"bitflip": report_bitflip, "snake": report_snake}[args.study]
    try:
        written = report(args.runs, args.out)
    except RunError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print("\n".join(str(path) for path in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
