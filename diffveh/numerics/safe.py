"""NaN-safe and smooth primitives for differentiated code paths.

Every function here has finite values *and* finite gradients everywhere, including the
points where its textbook counterpart is singular (``sqrt`` at 0, ``atan2`` at the origin,
``abs`` at 0). The singular points are handled with the double-``where`` pattern: the unsafe
branch is fed a harmless input, so its gradient is never ``0 * inf = nan`` (see the JAX FAQ,
"Gradients contain NaN where using where").

The smooth versions (``smooth_abs``, ``smooth_min`` ...) replace kinks by a hyperbola of width
``eps``; they differ from the exact function by at most ``eps`` (``smooth_abs``) or ``eps / 2``
(``smooth_min``/``smooth_max``). Choose ``eps`` in the units of the argument.
"""

from __future__ import annotations

import jax.numpy as jnp


def safe_sqrt(x, eps: float = 0.0):
    """``sqrt(max(x, 0))`` with a finite gradient at and below zero (gradient 0 there)."""
    positive = x > eps
    x_safe = jnp.where(positive, x, 1.0)
    return jnp.where(positive, jnp.sqrt(x_safe), jnp.sqrt(jnp.maximum(eps, 0.0)))


def safe_norm(x, axis: int = -1, eps: float = 0.0):
    """Euclidean norm with a zero (not NaN) gradient at the zero vector."""
    sq = jnp.sum(x * x, axis=axis)
    return safe_sqrt(sq, eps)


def safe_div(num, den, fallback: float = 0.0):
    """``num / den``, returning ``fallback`` (with zero gradient) where ``den == 0``."""
    nonzero = den != 0
    den_safe = jnp.where(nonzero, den, 1.0)
    return jnp.where(nonzero, num / den_safe, fallback)


def safe_atan2(y, x):
    """``atan2(y, x)`` whose gradient is 0 (not NaN) at the origin."""
    origin = (x == 0) & (y == 0)
    x_safe = jnp.where(origin, 1.0, x)
    return jnp.where(origin, 0.0, jnp.arctan2(y, x_safe))


def smooth_abs(x, eps):
    """``sqrt(x^2 + eps^2)``: a smooth ``|x|``, exact to within ``eps``."""
    return jnp.sqrt(x * x + eps * eps)


def smooth_sign(x, eps):
    """``x / sqrt(x^2 + eps^2)``: a smooth ``sign(x)`` with transition width ``eps``."""
    return x / jnp.sqrt(x * x + eps * eps)


def smooth_max(a, b, eps):
    """Smooth ``max(a, b)``; never below the true max, at most ``eps / 2`` above it."""
    return 0.5 * (a + b + jnp.sqrt((a - b) ** 2 + eps * eps))


def smooth_min(a, b, eps):
    """Smooth ``min(a, b)``; never above the true min, at most ``eps / 2`` below it."""
    return 0.5 * (a + b - jnp.sqrt((a - b) ** 2 + eps * eps))


def smooth_relu(x, eps):
    """Smooth ``max(x, 0)`` (hyperbolic), at most ``eps / 2`` above it."""
    return smooth_max(x, 0.0, eps)


def smooth_clip(x, lo, hi, eps):
    """Smooth clip of ``x`` to ``[lo, hi]`` built from :func:`smooth_min`/:func:`smooth_max`."""
    return smooth_min(smooth_max(x, lo, eps), hi, eps)
