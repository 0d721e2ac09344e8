"""The old name of :mod:`diffveh.cli.distributed`: ``python -m diffveh.distributed ...`` still
works (docs/distributed.md)."""

if __name__ == "__main__":
    from diffveh.cli.distributed import main

    raise SystemExit(main())
