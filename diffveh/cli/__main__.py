"""``python -m diffveh.cli``: the same as the ``diffveh`` command."""

from diffveh.cli.app import console_main

if __name__ == "__main__":
    console_main()
