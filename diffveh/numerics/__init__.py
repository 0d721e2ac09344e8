"""Layer 0, numerics: smooth and NaN-safe primitives, fast transcendentals, integrators, the
time loop, the XLA flags and the parameter field specs. Imports nothing else of diffveh.
"""
