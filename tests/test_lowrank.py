"""The low-rank table (diffveh.numerics.lowrank): a read's derivative equals the dense table's.

The lap reads its reference speed through :func:`diffveh.numerics.lowrank.read`, whose
derivative to the four speed-profile limits goes through the profile's Jacobian instead of a
cotangent of every sample. These tests check it against the thing it replaces, the plain
read of the differentiable profile (:func:`diffveh.driving.track.periodic_interp`), in both
modes, under ``jit`` and ``vmap``, and for a derivative that does not go through the limits
(the track's curvature, which stays in the table's values).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.flatten_util import ravel_pytree
from jax.test_util import check_grads

from diffveh.driving import centreline
from diffveh.driving import speed_profile as sp
from diffveh.driving.track import periodic_interp
from diffveh.numerics import lowrank

LIMITS = sp.SpeedProfileParams(a_lat_max=7.5, a_brake_max=6.0, a_drive_max=2.5, v_max=40.0)
#: [m] query points: on straights and in corners, one past the lap length (periodic)
QUERIES = np.array([3.0, 57.5, 120.25, 201.0, 333.3])


@pytest.fixture(scope="module")
def oval():
    """A 50 m x 30 m ellipse (curvature 0.012-0.056 1/m): braking and drive zones."""
    t = np.linspace(0.0, 2.0 * np.pi, 120, endpoint=False)
    pts = np.stack([50.0 * np.cos(t), 30.0 * np.sin(t)], axis=1)
    return centreline.process(pts, np.full(120, 4.0), np.full(120, 4.0), correct_widths=False)


def _reads(track, theta, q, low_rank, curvature_scale=1.0):
    """The profile of ``theta`` (a raveled SpeedProfileParams) read at ``q``."""
    _, unravel = ravel_pytree(LIMITS)
    trk = dataclasses.replace(track, curvature=track.curvature * curvature_scale)

    def profile(th):
        return sp.speed_profile(trk, unravel(th))

    if low_rank:
        return lowrank.read(periodic_interp, lowrank.of(profile, theta), trk.length, q)
    return periodic_interp(profile(theta), trk.length, q)


def test_read_values_equal_the_plain_read(oval):
    theta, _ = ravel_pytree(LIMITS)
    q = jnp.asarray(QUERIES)

    def f(low):
        return jax.jit(lambda th, q: _reads(oval, th, q, low))(theta, q)

    np.testing.assert_array_equal(f(True), f(False))


@pytest.mark.parametrize("mode", [jax.jacfwd, jax.jacrev])
def test_derivatives_equal_the_dense_tables(oval, mode):
    """d read / d (limits, query, curvature scale): low-rank = dense, forward and reverse."""
    theta, _ = ravel_pytree(LIMITS)
    q = jnp.asarray(QUERIES)
    for argnum in (0, 1, 2):

        def f(th, q, c, low):
            return _reads(oval, th, q, low, c)

        args = (theta, q, jnp.asarray(1.1))
        new = jax.jit(mode(lambda *a: f(*a, True), argnums=argnum))(*args)
        old = jax.jit(mode(lambda *a: f(*a, False), argnums=argnum))(*args)
        scale = float(jnp.max(jnp.abs(old)))
        assert scale > 0.0  # every argument moves the reads
        np.testing.assert_allclose(new, old, rtol=1e-12, atol=1e-12 * scale)


def test_gradients_match_central_differences(oval):
    theta, _ = ravel_pytree(LIMITS)
    q = jnp.asarray(QUERIES)
    check_grads(
        jax.jit(lambda th, q: _reads(oval, th, q, True)),
        (theta, q),
        order=1,
        modes=("fwd", "rev"),
        eps=1e-4,
        atol=1e-6,
        rtol=1e-6,
    )


def test_vmap_over_limits_equals_one_at_a_time(oval):
    base, _ = ravel_pytree(LIMITS)
    thetas = base * jnp.array([[1.0], [0.9], [1.1]])
    q = jnp.asarray(QUERIES)

    def g(th):
        return jnp.sum(_reads(oval, th, q, True))

    batched = jax.jit(jax.vmap(jax.grad(g)))(thetas)
    grad = jax.jit(jax.grad(g))
    single = np.stack([np.asarray(grad(th)) for th in thetas])
    np.testing.assert_allclose(batched, single, rtol=1e-12, atol=1e-13 * np.max(np.abs(single)))


def test_a_constant_table_keeps_every_derivative_in_its_values(oval):
    """P = 0 (the envelope's profile): the read is the plain one, derivatives included."""
    theta, unravel = ravel_pytree(LIMITS)
    q = jnp.asarray(QUERIES)

    def f(th, low):
        v = sp.speed_profile(oval, unravel(th))
        table = lowrank.constant(v) if low else v
        return (
            lowrank.read(periodic_interp, table, oval.length, q)
            if low
            else periodic_interp(table, oval.length, q)
        )

    np.testing.assert_allclose(
        jax.jit(jax.jacrev(lambda th: f(th, True)))(theta),
        jax.jit(jax.jacrev(lambda th: f(th, False)))(theta),
        rtol=1e-13,
        atol=1e-15,
    )
