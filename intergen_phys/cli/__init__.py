"""The ``intergen-phys`` command line (also ``python -m intergen_phys``): one module per subcommand.

Exit codes: 0 success, 1 some items of a batch failed (the rest were done), 2 bad input
or usage (nothing written), 3 the audit gate failed (an artifact rate rose above the baseline),
130 stopped by Ctrl-C (what was finished is kept, nothing is half-written).
"""

from __future__ import annotations

import argparse
import os
import sys

from intergen_phys.cli import audit, convert, data, demo, evaluate, project, sample, train, view
from intergen_phys.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_GATE,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_PARTIAL,
    error_line,
    written,
)
from intergen_phys.errors import IntergenPhysError

__all__ = ["EXIT_BAD_INPUT", "EXIT_GATE", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_PARTIAL", "build_parser", "main"]

SUBCOMMANDS = (convert, data, sample, train, audit, project, view, demo, evaluate)

THREADS_HELP = ("compute threads (PyTorch, OpenMP, BLAS); default: $OMP_NUM_THREADS when set, else the cores "
                "this process may use ({cores} here), never more. On a machine shared with other jobs give each "
                "job its share, e.g. --threads 1")


def leaf_parsers(parser: argparse.ArgumentParser):
    """The parsers that run a command (``data build-cmu``, not ``data``)."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield parser
    for action in subs:
        for child in dict.fromkeys(action.choices.values()):
            yield from leaf_parsers(child)


def build_parser() -> argparse.ArgumentParser:
    from intergen_phys.threads import usable_cores

    parser = argparse.ArgumentParser(prog="intergen-phys", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for module in SUBCOMMANDS:
        module.register(sub)
    for leaf in leaf_parsers(parser):
        leaf.add_argument("--threads", type=int, metavar="N", help=THREADS_HELP.format(cores=usable_cores()))
    return parser


def apply_threads(requested: int | None) -> int:
    """Limit this process to ``--threads`` (or the default, :data:`THREADS_HELP`); a count above the
    usable cores is lowered to them with a one-line notice."""
    from intergen_phys.threads import at_most_usable_cores, limit_threads, usable_cores

    if requested is None:
        env = os.environ.get("OMP_NUM_THREADS", "")
        requested = int(env) if env.isdigit() and int(env) >= 1 else usable_cores()
    elif requested < 1:
        raise IntergenPhysError(f"--threads must be >= 1, got {requested}")
    return limit_threads(at_most_usable_cores(requested, "--threads"))


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    written.clear()
    try:
        args.threads = apply_threads(getattr(args, "threads", None))  # the count in use, for the commands
        return args.func(args)
    except IntergenPhysError as err:
        print(f"error: {error_line(err)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        kept = f"kept {len(written)} finished file(s): {', '.join(map(str, written))}" if written else \
            "nothing was written"
        print(f"interrupted: {kept}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # Whoever read our output stopped (``| head``): stop quietly, as command-line tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
