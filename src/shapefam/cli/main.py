"""The ``shapefam`` command: a thin layer of argparse over library calls.

Each sub-command lives in its own module with a ``register(subparsers)`` function; the
``COMMANDS`` registry below lists them explicitly (no import magic). Errors print as one line
and a non-zero exit code; ``--debug`` shows the traceback.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys

from shapefam import __version__
from shapefam.errors import InputError

# name -> module path; a module must define register(subparsers).
COMMANDS: dict[str, str] = {
    "info": "shapefam.cli.info",
    "render": "shapefam.cli.render",
    "convert": "shapefam.cli.convert",
    "demo": "shapefam.cli.demo",
    "collection": "shapefam.cli.collection",
    "procedural": "shapefam.cli.procedural",
    "train": "shapefam.cli.train",
    "suggest": "shapefam.cli.suggest",
    "dataset": "shapefam.cli.dataset",
    "serve": "shapefam.cli.serve",
    "descriptors": "shapefam.cli.descriptors",
    "correspond": "shapefam.cli.correspond",
    "bsm": "shapefam.cli.bsm",
}

EXIT_INPUT_ERROR = 2
EXIT_FAILURE = 1


class CommandError(Exception):
    """A failure the command reports as one line (not bad input, not a bug)."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shapefam",
        description="Learn, analyse and synthesize 3D shape families.",
    )
    parser.add_argument("--version", action="version", version=f"shapefam {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logging")
    parser.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_path in COMMANDS.items():
        try:
            module = importlib.import_module(module_path)
        except ModuleNotFoundError as exc:
            if exc.name == module_path:  # the sub-command is not written yet
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.DEBUG if args.debug else logging.WARNING if args.quiet else logging.INFO
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_INPUT_ERROR
    try:
        result = args.func(args)
        return int(result or 0)
    except KeyboardInterrupt:
        print("shapefam: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # one clear line unless --debug
        if args.debug:
            raise
        kind = "error" if isinstance(exc, (InputError, CommandError, OSError)) else type(exc).__name__
        print(f"shapefam: {kind}: {exc}", file=sys.stderr)
        return EXIT_INPUT_ERROR if isinstance(exc, InputError) else EXIT_FAILURE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
