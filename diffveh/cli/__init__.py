"""The command line (``diffveh ...``): the top layer, built on everything below."""

from diffveh.cli.app import console_main, main

__all__ = ["console_main", "main"]
