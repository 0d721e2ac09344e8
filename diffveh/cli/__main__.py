"""``python -m diffveh.cli``: the same as the ``diffveh`` command."""

from diffveh.cli.app import main

if __name__ == "__main__":
    raise SystemExit(main())
