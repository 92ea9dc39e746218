"""The ``regen-mj`` command line (`build_parser` lists the commands, `main` runs one).

Bad input exits with status 2 and one line on stderr naming the value and the accepted range;
nothing is written before the input has been checked. Each `regen_mj.errors` class has its own
exit status (`EXIT_STATUSES`, printed by ``regen-mj --help``).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from typing import Sequence

from .. import interrupts
from ..argparsing import Parser
from ..errors import OutputError, RegenMjError
from ..params import ParameterError
from . import (analytic, bench, compare, episode, generator, leaderboard, log, presets, reproduce, response,
               rig, run, sweep, tune, view)
from .options import add_quiet

DESCRIPTION = ("regen-mj: vehicle suspensions with an electromagnetic energy-regenerative MR damper "
               "(ELEMRD) in MuJoCo; reproduces Wei et al., World Electric Vehicle Journal 2025.")
# What `main` exits with (regen_mj/errors.py): documented in --help and the README.
EXIT_STATUSES = (
    (0, "success"),
    (2, "bad input: a value out of range, a malformed file, or a name that does not exist"),
    (3, "the simulation failed (divergence, a regime the model cannot represent)"),
    (4, "a file or folder could not be read or written"),
    (5, "a helper process (meshcat server, worker pool) failed"),
    (130, "interrupted (Ctrl-C)"),
)
EPILOG = ("--vehicle, --weights and --generator take a shipped name (listed by regen-mj presets) or a "
          "path.\n\nexit status:\n" + "\n".join(f"  {code:>3}  {text}" for code, text in EXIT_STATUSES))



def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="regen-mj", description=DESCRIPTION, epilog=EPILOG,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser, title="commands",
                                metavar="COMMAND")
    # The order here is the order of ``regen-mj --help``; each module's parser imports nothing heavy.
    for command in (run, log, view, compare, rig, analytic, bench, tune, reproduce, response, leaderboard,
                    episode, generator, sweep, presets):
        command.add_parser(sub)
    add_quiet(parser)
    return parser


COMMANDS = {"generator": generator.cmd, "run": run.cmd, "view": view.cmd, "log": log.cmd, "compare": compare.cmd,
            "rig": rig.cmd, "analytic": analytic.cmd, "bench": bench.cmd, "tune": tune.cmd,
            "reproduce": reproduce.cmd, "presets": presets.cmd, "response": response.cmd,
            "leaderboard": leaderboard.cmd, "sweep": sweep.cmd, "episode": episode.cmd}


def _stdout_gone() -> None:
    """stdout is a closed pipe: point it at /dev/null so that the interpreter's final flush
    does not print a second error (Python's documented recipe for SIGPIPE)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; errors end with one line on stderr and the status of `regen_mj.errors`
    (2 bad input, 3 simulation, 4 output, 5 helper process; 130 Ctrl-C, 143 SIGTERM)."""
    with interrupts.handled():  # SIGTERM raises, so every `finally` runs (regen_mj/interrupts.py)
        return _main(argv)


def _interrupted(exc: KeyboardInterrupt) -> int:
    signum = interrupts.signum_of(exc)
    what = "terminated" if signum == signal.SIGTERM else "interrupted"
    print(f"regen-mj: {what}" + (f"; {exc}" if str(exc) else ""), file=sys.stderr)
    return 128 + signum


def _main(argv: Sequence[str] | None) -> int:
    import errno

    try:
        from ..progress import quiet

        args = build_parser().parse_args(argv)
        for option in ("html", "mcap", "plot", "out"):  # '' would read as "not given" and write nothing
            if getattr(args, option, None) is not None and not str(getattr(args, option)).strip():
                raise ParameterError(f"--{option} '': an empty path is no file or folder name")
        with quiet(getattr(args, "quiet", False)):
            status = COMMANDS[args.command](args)
        if sys.stdout is None:  # started with stdout closed (>&-): nowhere to print
            raise OSError(errno.EBADF, "standard output is closed")
        sys.stdout.flush()  # a closed pipe or a full disk shows here, not at interpreter exit
        return status
    except RegenMjError as exc:
        message = str(exc)
        print(message if message.startswith("regen-mj") else f"regen-mj: error: {message}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt as exc:
        return _interrupted(exc)
    except BrokenPipeError:
        _stdout_gone()
        print("regen-mj: error: output pipe closed before the output was written (broken pipe)",
              file=sys.stderr)
        return OutputError.exit_status
    except OSError as exc:  # ENOSPC, EIO, EACCES, ... on an output: one line, status 4
        if exc.errno == errno.EPIPE:
            _stdout_gone()
        where = repr(exc.filename) if exc.filename else "standard output or a file"
        print(f"regen-mj: error: {where}: {exc.strerror or type(exc).__name__}", file=sys.stderr)
        return OutputError.exit_status
    except RecursionError:
        print("regen-mj: error: an input file is nested too deeply to be read", file=sys.stderr)
        return ParameterError.exit_status
    except MemoryError:
        print("regen-mj: error: out of memory; ask for a shorter run, fewer simulations or a larger "
              "timestep", file=sys.stderr)
        return ParameterError.exit_status
    except Exception as exc:  # an interruption a C extension turned into its own error
        interrupt = interrupts.interruption(exc)
        if interrupt is None:
            raise
        return _interrupted(interrupt)

