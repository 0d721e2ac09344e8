"""``python -m diffveh.cli``: the same as the ``diffveh`` command."""

from diffveh.cli.app import main

raise SystemExit(main())
