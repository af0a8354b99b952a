"""The ``selfsense`` command line.

Every command has ``--help``; errors are printed as one line on stderr. Exit codes that
scripts can rely on: 0 success, 1 a run that failed (e.g. a target not met, no data),
2 bad usage or bad input (a file, a parameter).
"""

from __future__ import annotations

import argparse
import sys

from selfsense.cli import bench, calibrate, control, demo, design, estimate, simulate

COMMANDS = {
    "demo": demo,
    "simulate": simulate,
    "estimate": estimate,
    "calibrate": calibrate,
    "control": control,
    "design": design,
    "bench": bench,
}

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``selfsense`` command."""
    p = argparse.ArgumentParser(
        prog="selfsense",
        description="Capacitive self-sensing and closed-loop control of soft electrostatic actuators.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, mod in COMMANDS.items():
        sp = sub.add_parser(name, help=mod.HELP, description=mod.__doc__)
        sp.add_argument("--quiet", action="store_true", help="print nothing but errors")
        sp.add_argument(
            "--json", metavar="FILE", help="also write the results as JSON to FILE ('-' for stdout)"
        )
        mod.add_arguments(sp)
        sp.set_defaults(run=mod.run)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``selfsense`` command; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args))
    except (ValueError, TypeError, OSError, KeyError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"selfsense {args.command}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
