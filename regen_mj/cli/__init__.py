"""The ``regen-mj`` command line: `build_parser` lists the commands, `main` runs one.

One module per command (`run`, `log`, `view`, `compare`, `rig`, `analytic`, `bench`, `tune`,
`reproduce`, `response`, `leaderboard`, `episode`, `generator`, `sweep`, `presets`), each with
``add_parser(sub)`` and ``cmd(args)``; `app` builds the parser, dispatches and turns errors into
one line and an exit status. The shared option helpers are `options` and the printing helpers
`output`; the full car's hooks for ``run``/``analytic``/``view --model full_car`` are `full_car`.
No command module imports another; they all import `options` and `output`, which import none of them.
"""

import sys

try:
    # The command modules' imports, before `main` has its handlers: a Ctrl-C that lands here (the
    # command's start-up, under load) is the one line too, as in regen_mj/__init__.py.
    from .app import COMMANDS, DESCRIPTION, EPILOG, EXIT_STATUSES, build_parser, main
    from .options import CONTROLLER_OPTIONS, FULL_CAR_ONLY, add_run_command, damping_of, integer_at_least
    from .output import REPORT_UNITS, ROWS, print_report, warmup_note, warn_regime
except KeyboardInterrupt:
    if sys.argv and sys.argv[0].endswith("regen-mj"):  # Ctrl-C in the command's start-up: one line
        print("regen-mj: interrupted", file=sys.stderr)
        raise SystemExit(130) from None
    raise

__all__ = ["COMMANDS", "CONTROLLER_OPTIONS", "DESCRIPTION", "EPILOG", "EXIT_STATUSES", "FULL_CAR_ONLY",
           "REPORT_UNITS", "ROWS", "add_run_command", "build_parser", "damping_of", "integer_at_least", "main",
           "print_report", "warmup_note", "warn_regime"]
