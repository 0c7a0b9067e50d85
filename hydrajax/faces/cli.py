"""The ``hydrajax`` command line: a thin face over the workflows.

Each command lives in its own module under ``hydrajax.faces`` and exposes
``register(subparsers)``, which adds its sub-parser and sets ``func``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: Modules that contribute commands, in the order they appear in ``--help``.
COMMAND_MODULES = ("hydrajax.faces.run_cmd", "hydrajax.faces.fit_cmd", "hydrajax.faces.chart_cmd",
                   "hydrajax.faces.diagnose_cmd")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hydrajax",
        description="Simulate, sweep, fit and diagnose electro-hydraulic servo systems.",
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from hydrajax import __version__

        print(__version__)
        return 0
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
