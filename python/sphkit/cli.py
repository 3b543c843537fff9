"""The ``sphkit`` command line."""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sphkit", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    kern = sub.add_parser("kernels", help="plot every kernel and its derivatives; write the constants table")
    kern.add_argument("--out", default="sphkit-kernels", help="output folder (default: sphkit-kernels)")
    paper = sub.add_parser("paper", help="reproduce the paper's table and figures; error against run time")
    paper.add_argument("--out", default="sphkit-report", help="output folder (default: sphkit-report)")
    paper.add_argument("--quick", action="store_true", help="a reduced sweep (for tests), well under a minute")
    args = parser.parse_args(argv)
    if args.command == "paper":
        from .paper import run_paper

        paths = run_paper(args.out, quick=args.quick)
        print(f"wrote {len(paths)} files to {args.out}; start with {args.out}/report.md")
    if args.command == "kernels":
        from .figures.kernels import write_kernel_report

        for path in write_kernel_report(args.out):
            print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
