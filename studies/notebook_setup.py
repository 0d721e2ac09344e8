"""The first cell every notebook runs: the XLA flag, float64, modest figures, the quick switch.

``DIFFVEH_NB_QUICK``: ``"1"`` (the default, what CI runs) selects the quick settings, ``"0"``
the full ones; anything else is refused (notebooks/README.md).
"""

from __future__ import annotations

import os

import jax
import matplotlib

from diffveh.numerics import xla


def configure() -> bool:
    """Set up a notebook's process; returns True for the quick settings."""
    xla.configure()  # diffveh's XLA flag (docs/performance.md), before the first JAX computation
    jax.config.update("jax_enable_x64", True)  # float64 throughout (the library never sets it)
    matplotlib.rcParams["figure.dpi"] = 72  # modest figures: the notebooks are committed with them
    quick = os.environ.get("DIFFVEH_NB_QUICK", "1")
    if quick not in ("0", "1"):
        raise ValueError(f"DIFFVEH_NB_QUICK must be 0 or 1, not {quick!r}")
    return quick == "1"
