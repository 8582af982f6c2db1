"""The `cvpst` command line: a thin layer that parses arguments and calls the Python API.

Each sub-command lives in its own module under `cvpst/commands/` and exposes
`HELP`, `add_arguments(parser)` and `run(args) -> int`. Errors of user input
(anything derived from `ValueError` that the API raises on purpose, see
`cvpst.errors.USER_ERRORS`) end with exit status 2 and the message, never a
traceback. A missing C compiler (the DP's sweep is C) ends with status 1 and the message.
"""
from __future__ import annotations

import argparse
import importlib
import sys

#: sub-command name -> module under cvpst.commands
COMMANDS = {
    "map": "map_",
    "validate": "validate",
    "plot-map": "plot_map",
    "cycles": "cycles",
    "simulate": "simulate",
    "optimise": "optimise",
    "compare": "compare",
    "report": "report",
    "sweep": "sweep",
    "schedule-map": "schedule_map",
    "sensitivity": "sensitivity",
    "vehicles": "vehicles",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cvpst",
        description="Power-split CVT (CVPST) transmission models, drive cycles and optimal control.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(f"cvpst.commands.{module_name}")
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    from cvpst.errors import USER_ERRORS
    from models.compiled import CompilerError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except USER_ERRORS as exc:
        print(f"cvpst {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except CompilerError as exc:
        print(f"cvpst {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # e.g. `cvpst map ... | head`
        return 0


if __name__ == "__main__":
    sys.exit(main())
