"""python -m ge_drake.export check DIR | replay DIR (see `ge_drake.export`)."""

from __future__ import annotations

import sys
from pathlib import Path

from ge_drake.core.validation import OneLineParser
from ge_drake.export.checks import check_dir
from ge_drake.export.limits import ExportError
from ge_drake.export.replay import replay_dir


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m ge_drake.export", description="Check or replay an exported UR5e action set.")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, text in (
        ("check", "validate every file against the UR5e's limits"),
        ("replay", "drive the station's arm along the files; report the flange deviation"),
    ):
        p = sub.add_parser(name, help=text)
        p.add_argument("dir", type=Path)
    args = parser.parse_args(argv)
    try:
        if args.command == "check":
            for line in check_dir(args.dir):
                print(line)
        else:
            for r in replay_dir(args.dir):
                print(f"{r['action']}: max flange deviation {1000 * r['max_flange_deviation_m']:.2f} mm")
    except (ExportError, OSError) as error:
        print(f"error: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
