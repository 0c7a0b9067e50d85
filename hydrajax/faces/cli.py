"""The ``hydrajax`` command line: a thin face over the workflows.

Each command lives in its own module under ``hydrajax.faces`` and exposes
``register(subparsers)``, which adds its sub-parser and sets ``func``.
``hydrajax --help`` lists the commands from :data:`COMMANDS` without importing
them; ``hydrajax COMMAND ...`` imports only that command's module.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from hydrajax import __version__
from hydrajax.kernel import devices, program_cache

#: The commands, in the order ``--help`` lists them: name -> (module, one-line help).
COMMANDS = {
    "run": ("hydrajax.faces.run_cmd", "run a sweep configuration (TOML)"),
    "fit": ("hydrajax.faces.fit_cmd", "fit a model to data (TOML configuration)"),
    "predict": ("hydrajax.faces.predict_cmd", "evaluate a fitted or diagnosed model on new inputs"),
    "chart": ("hydrajax.faces.chart_cmd",
              "a-priori accuracy of the simplified valve model from the stored chart"),
    "diagnose": ("hydrajax.faces.diagnose_cmd", "find the effect the model is missing"),
    "linearise": ("hydrajax.faces.linearise_cmd", "poles and frequency response of a circuit"),
    "design": ("hydrajax.faces.design_cmd", "design the excitation of a diagnosis test"),
}

#: Commands that compile programs: they take ``--no-cache`` and use the program
#: cache (:mod:`hydrajax.kernel.program_cache`) and every CPU core otherwise.
COMPILING = ("run", "fit", "predict", "diagnose", "design")


def plain_text(text: str) -> str:
    """Docstring markup as a terminal shows it: ``x`` and :func:`x` become x."""
    return re.sub(r":\w+:`~?([^`]+)`", r"\1", text).replace("``", "")


class _PlainFormatter(argparse.HelpFormatter):
    """Help text without docstring markup, wrapped after the markup is removed
    (descriptions and option help come from the command modules' docstrings)."""

    def _fill_text(self, text, width, indent):
        return super()._fill_text(plain_text(text), width, indent)

    def _split_lines(self, text, width):
        return super()._split_lines(plain_text(text), width)

    def add_argument(self, action):
        super().add_argument(action)
        # argparse measures the command names one indent shallower than it prints
        # them, so the longest name's help would wrap onto the next line
        if isinstance(action, argparse._SubParsersAction):
            longest = max((len(name) for name in action.choices), default=0)
            self._action_max_length = max(self._action_max_length,
                                          longest + self._current_indent + 4)


class _PlainParser(argparse.ArgumentParser):
    """An argument parser that formats its help with :class:`_PlainFormatter`."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _PlainFormatter)
        super().__init__(*args, **kwargs)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; the sub-parser of ``command`` (if one of :data:`COMMANDS`) is built
    by its module, every other command is listed by name and help only."""
    parser = _PlainParser(
        prog="hydrajax",
        description="Simulate, sweep, fit and diagnose electro-hydraulic servo systems.",
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="subcommand", metavar="COMMAND", parser_class=_PlainParser)
    for name, (module, help_line) in COMMANDS.items():
        if name == command:
            importlib.import_module(module).register(sub)
            if name in COMPILING:
                sub.choices[name].add_argument(
                    "--no-cache", action="store_true",
                    help="compile every program afresh and store nothing (default: load and "
                         f"store compiled programs in ${program_cache.FOLDER_VARIABLE}, else "
                         "~/.cache/hydrajax)")
        else:
            sub.add_parser(name, help=help_line, add_help=False)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command)
    args = parser.parse_args(argv)
    if args.version:
        print(__version__)
        return 0
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    if args.subcommand not in COMPILING:
        return int(args.func(args) or 0)
    devices.use_host_cores()
    if args.no_cache:  # compile afresh even where this process enabled a cache before
        program_cache.disable()
        folder = None
    else:
        folder = program_cache.enable()
    with program_cache.CacheUse() as use:
        code = int(args.func(args) or 0)
    if folder is not None and args.subcommand != "run":  # run's summary names its one program
        print(f"[hydrajax {args.subcommand}] compiled programs: {use.describe()}", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
