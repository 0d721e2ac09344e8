"""Layer 2, what is driven and how: the track, the reference speed profile and the driver.
Imports :mod:`diffveh.numerics` and :mod:`diffveh.model`.
"""
