"""Figures (matplotlib): the lap, the track, the envelope, sweeps, steady state, manoeuvres.

Every figure is a :class:`matplotlib.figure.Figure` made without pyplot, so importing this
package never selects a backend or keeps figures alive: the command line saves them
(:func:`diffveh.io.output.save_figure`), a notebook displays them as they are.
"""

from __future__ import annotations

from matplotlib.figure import Figure


def figure(*, figsize=None, constrained_layout: bool = False) -> Figure:
    """A new figure, not registered with pyplot (garbage-collected like any object)."""
    return Figure(figsize=figsize, layout="constrained" if constrained_layout else None)


def subplots(*args, figsize=None, constrained_layout: bool = False, **kwargs):
    """``(fig, axes)`` like :func:`matplotlib.pyplot.subplots`, without pyplot."""
    fig = figure(figsize=figsize, constrained_layout=constrained_layout)
    return fig, fig.subplots(*args, **kwargs)
