"""The ``selfsense`` command line.

Every command has ``--help``; errors are printed as one line on stderr (never a
traceback; ``SELFSENSE_TRACEBACK=1`` shows it). Exit codes that scripts can rely on:
0 success, 1 a run that failed (e.g. a target not met, no data, an internal error),
2 bad usage or bad input (a flag, a file, a parameter), 130 interrupted (Ctrl-C), 143
terminated (SIGTERM).
A command that fails or is interrupted leaves its output files as they were (every file
is written atomically; a streamed recording keeps the rows so far in ``<name>.partial``,
marked incomplete).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator
from typing import Any

from selfsense.cli import bench, calibrate, control, demo, design, estimate, simulate
from selfsense.cli._output import check_output

COMMANDS = {
    "demo": demo,
    "simulate": simulate,
    "estimate": estimate,
    "calibrate": calibrate,
    "control": control,
    "design": design,
    "bench": bench,
}

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (and exit 2)."""

    def error(self, message: str) -> Any:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _one_line(e: BaseException) -> str:
    text = str(e).strip()
    if isinstance(e, KeyError) and not hasattr(e, "parameter") and len(e.args) == 1:
        text = f"missing key {e.args[0]!r}"
    return text.splitlines()[0] if text else type(e).__name__


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that a command stops the same clean way."""


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """Let SIGTERM stop a command the way Ctrl-C does (files left as they were), where
    the signal has its default action and this is the main thread; restored after."""

    def handler(signum: int, frame: Any) -> None:
        raise Terminated("terminated (SIGTERM)")

    main = threading.current_thread() is threading.main_thread()
    if not (main and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL):
        yield
        return
    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``selfsense`` command."""
    p = _Parser(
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
    name = f"selfsense {args.command}"
    try:
        with _terminate_as_interrupt():
            check_output(getattr(args, "json", None), "--json")  # before any work
            return int(args.run(args))
    except KeyboardInterrupt as e:
        print(f"{name}: {_one_line(e) if str(e) else 'interrupted'}", file=sys.stderr)
        return EXIT_TERMINATED if isinstance(e, Terminated) else EXIT_INTERRUPTED
    except (
        ValueError,
        TypeError,
        OSError,
        KeyError,
        MemoryError,
        ArithmeticError,
        ImportError,
    ) as e:
        if os.environ.get("SELFSENSE_TRACEBACK"):
            raise
        print(f"{name}: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as e:  # noqa: BLE001 - a bug: still one line, never a traceback
        if os.environ.get("SELFSENSE_TRACEBACK"):
            raise
        print(
            f"{name}: internal error: {type(e).__name__}: {_one_line(e)} "
            "(SELFSENSE_TRACEBACK=1 shows where)",
            file=sys.stderr,
        )
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
