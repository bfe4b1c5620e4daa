"""The `reflexc` command line: one module per command family; only this package prints."""

from reflexc.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
