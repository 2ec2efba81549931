"""The ``formation`` command: each subcommand parses its arguments and calls a plain function."""

from formation.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
