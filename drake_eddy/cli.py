"""The ``drake-eddy`` command."""

import argparse
import sys


def main(argv=None):
    parser = argparse.ArgumentParser(prog="drake-eddy", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    physics = commands.add_parser(
        "physics", help="print the canonical-case wrench table and plot the models (physics.md section 5)")
    physics.add_argument("--out", default="out/physics", help="output folder (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.command == "physics":
        from drake_eddy import physics_report
        physics_report.run(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
