"""The shared time loop: early exit, records, batches ending at the slowest member, modes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffveh.numerics import loop


def _chunk(c, k):
    """A toy 'lap': position x advances by v per chunk until it reaches 10; records x."""
    x, v, done = c
    x = jnp.where(done, x, x + v)
    done = done | (x >= 10.0)
    return (x, v, done), x


def _start(v):
    return (jnp.zeros_like(v), v, jnp.zeros(jnp.shape(v), bool))


@pytest.mark.parametrize("block", [1, 3, 7, 100])
def test_early_exit_matches_full_scan(block):
    c0 = _start(jnp.asarray(1.5))
    (x, _, done), recs, n = loop.run(_chunk, c0, 20, stop=lambda c: c[2], block=block)
    (x_f, _, _), recs_f, n_f = loop.run(_chunk, c0, 20, early_exit=False, block=block)
    assert bool(done) and float(x) == float(x_f) == 10.5
    assert int(n_f) == 20
    # 7 chunks reach 10.5; the loop stops at the end of the block holding the 7th chunk
    assert int(n) == min(20, block * -(-7 // block))
    np.testing.assert_array_equal(np.asarray(recs)[: int(n)], np.asarray(recs_f)[: int(n)])
    assert np.all(np.asarray(recs)[int(n) :] == 0.0)  # never reached: the fill


def test_batch_ends_with_its_slowest_member():
    """Under vmap the loop runs until every member stops (the slowest, v = 1, needs 10
    chunks and gets them); each member's carry and count freeze where it stopped."""
    v = jnp.asarray([5.0, 1.0, 2.5])
    run = jax.vmap(lambda v: loop.run(_chunk, _start(v), 50, stop=lambda c: c[2], block=1))
    (x, _, done), recs, n = run(v)
    assert np.all(np.asarray(done))
    np.testing.assert_allclose(np.asarray(x), [10.0, 10.0, 10.0])
    np.testing.assert_array_equal(np.asarray(n), [2, 10, 4])
    np.testing.assert_allclose(np.asarray(recs)[0, :3], [5.0, 10.0, 0.0])  # then the fill


def test_forward_mode_through_the_early_exit_and_reverse_through_the_scan():
    def final_x(v, early):
        (x, _, _), _, _ = loop.run(_chunk, _start(v), 20, stop=lambda c: c[2], early_exit=early)
        return x

    # x = v * ceil(10 / v): derivative ceil(10 / v) = 7 at v = 1.5
    _, dx = jax.jvp(lambda v: final_x(v, True), (1.5,), (1.0,))
    assert float(dx) == 7.0
    assert float(jax.grad(lambda v: final_x(v, False))(1.5)) == 7.0
    with pytest.raises(ValueError, match=r"[Rr]everse-mode"):
        jax.grad(lambda v: final_x(v, True))(1.5)


def test_chunks_past_the_record_count_do_nothing():
    """With a block that does not divide the record count the last block is partial: the
    carry sees exactly n_records chunks."""
    count = lambda c, k: (c + 1, k)  # noqa: E731
    c, recs, n = loop.run(count, jnp.zeros((), jnp.int32), 10, block=4, early_exit=False)
    assert int(c) == 10 and int(n) == 10
    np.testing.assert_array_equal(np.asarray(recs), np.arange(10))
    c, recs, n = loop.run(count, jnp.zeros((), jnp.int32), 10, block=4)
    assert int(c) == 10 and int(n) == 10
    np.testing.assert_array_equal(np.asarray(recs), np.arange(10))
