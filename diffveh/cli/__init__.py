"""The command line (``diffveh ...``): the top layer, built on everything below."""

from diffveh.cli.app import main

__all__ = ["main"]
