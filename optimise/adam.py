"""Adam (optax) on a bounded parameter box, one jitted update step, history and best result.

The optimiser works on the unconstrained vector ``z`` of :class:`~optimise.space.Space`
(``x = lo + (hi - lo) sigmoid(z)``), so the parameters can never leave their box. One update
is one jitted function ``(z, opt_state, *args) -> (z', opt_state', x, cost, summary,
dcost/dx)``: the cost and its gradient at ``x(z)`` (reverse or forward mode, one helper for
both: :func:`make_value_and_grad`), the gradient in ``z`` by autodiff of the sigmoid map (its
vector-Jacobian product: no hand-written derivative), and the optax transformation
:meth:`Adam.optimizer`:

* :func:`zero_non_finite` (a finite-gradient guard): a non-finite gradient component is
  replaced by zero, so that step moves the other components only, and the guard's state
  says it happened (the history flags it as ``grad_finite = false``);
* ``optax.inject_hyperparams(optax.adam)``: the learning rate lives in the optimiser state, so
  changing it (:meth:`Adam.set_lr`, through ``optax.tree_utils.tree_set``), a schedule
  (:func:`lr_schedule`, ``optax.cosine_decay_schedule``) or resuming with another rate does
  not recompile.

:meth:`Adam.run` loops over steps with a tqdm progress bar on stderr (cost, lap time, best so
far), stops early when the relative cost change stays below ``tol`` for ``patience``
consecutive steps, keeps a history (one entry per evaluated point: parameters, cost terms,
lap figures, gradient) and the best entry: the lowest cost among completed laps that stayed on
track, did not spin and stayed finite. Ctrl-C (``KeyboardInterrupt``) ends the loop cleanly
with ``status = "interrupted"`` and everything evaluated so far; the caller decides what to
write. See docs/optimisation.md.

Example (a bowl with its minimum inside the box):
    >>> import jax.numpy as jnp
    >>> from optimise.space import Space
    >>> space = Space.create(["xi", "omega"])
    >>> def loss(x):
    ...     return 1.0 + jnp.sum((x - jnp.array([1.3, 2.2])) ** 2), {}
    >>> adam = Adam(loss, space, lr=0.2)
    >>> run = adam.run((), 300, adam.init([0.5, 4.0]), tol=1e-6, progress=False)
    >>> run.status
    'converged'
    >>> {k: round(v, 2) for k, v in run.best["params"].items()}
    {'xi': 1.3, 'omega': 2.2}

Why this module is longer than 400 lines: the optimiser's update, its finite-gradient guard and
forward-mode helper, the history and its JSON form (for ``--resume``) and the run loop with
early stopping are one optimiser; each part is used only by the others.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from tqdm import tqdm

from diffveh.sim.metrics import finite_or_none
from optimise.space import Space

#: Fields of the summary dict reported per step (those present are kept).
_FLAGS = ("completed", "off_track", "spun", "non_finite")
#: Gradient modes of :func:`make_value_and_grad`.
GRAD_MODES = ("reverse", "forward")


# ------------------------------------------------------------------------------ gradients
def forward_value_and_grad(fun: Callable) -> Callable:
    """``jax.value_and_grad(fun, has_aux=True)`` in forward mode (``jax.jacfwd``).

    ``fun(x, *args) -> (value, aux)`` with a scalar ``value``; returns ``f(x, *args) ->
    ((value, aux), dvalue/dx)``, computed in one forward pass with one tangent per component
    of ``x`` (the primal is evaluated once).

    Example:
        >>> import jax.numpy as jnp
        >>> f = forward_value_and_grad(lambda x, a: (a * jnp.sum(x**2), jnp.max(x)))
        >>> (value, aux), grad = f(jnp.array([1.0, 2.0]), 3.0)
        >>> float(value), float(aux), grad.tolist()
        (15.0, 2.0, [6.0, 12.0])
    """

    def value_and_grad(x, *args):
        def f(xx):
            value, aux = fun(xx, *args)
            return value, (value, aux)

        grad, (value, aux) = jax.jacfwd(f, has_aux=True)(x)
        return (value, aux), grad

    return value_and_grad


def make_value_and_grad(fun: Callable, mode: str = "reverse") -> Callable:
    """``f(x, *args) -> ((value, aux), dvalue/dx)`` of ``fun(x, *args) -> (value, aux)``.

    Args:
        fun: the function (pure; its first argument is differentiated).
        mode: ``"reverse"`` (``jax.value_and_grad``: one backward pass) or ``"forward"``
            (:func:`forward_value_and_grad`: one forward pass with a tangent per component).
    """
    if mode == "reverse":
        return jax.value_and_grad(fun, has_aux=True)
    if mode == "forward":
        return forward_value_and_grad(fun)
    raise ValueError(f"gradient mode {mode!r}: expected one of {', '.join(GRAD_MODES)}")


# ------------------------------------------------------------------------------ optax pieces
class ZeroNonFiniteState(NamedTuple):
    """State of :func:`zero_non_finite`: whether the last update had a non-finite entry."""

    found_non_finite: jax.Array


def zero_non_finite() -> optax.GradientTransformation:
    """A gradient transformation that replaces non-finite entries (NaN, +-inf) by zero.

    Unlike ``optax.zero_nans`` it also catches infinities; its state reports whether the
    last update had any. Chain it before the optimiser (``optax.chain``) so that a lap that
    went non-finite does not poison Adam's moments.

    Example:
        >>> import jax.numpy as jnp
        >>> guard = zero_non_finite()
        >>> g, state = guard.update(jnp.array([1.0, jnp.nan, -jnp.inf, 2.0]), guard.init(None))
        >>> g.tolist(), bool(state.found_non_finite)
        ([1.0, 0.0, 0.0, 2.0], True)
    """

    def init_fn(params):
        del params
        return ZeroNonFiniteState(found_non_finite=jnp.asarray(False))

    def update_fn(updates, state, params=None):
        del state, params
        leaves = jax.tree_util.tree_leaves(updates)
        found = jnp.asarray(False)
        for leaf in leaves:
            found = found | ~jnp.all(jnp.isfinite(leaf))
        updates = jax.tree_util.tree_map(
            lambda u: jnp.where(jnp.isfinite(u), u, jnp.zeros_like(u)), updates
        )
        return updates, ZeroNonFiniteState(found_non_finite=found)

    return optax.GradientTransformation(init_fn, update_fn)


def lr_schedule(lr: float, lr_final: float, steps: int) -> optax.Schedule:
    """Half-cosine learning rate from ``lr`` (step 0) to ``lr_final`` (step ``steps - 1``
    and after): ``optax.cosine_decay_schedule(lr, max(steps - 1, 1), lr_final / lr)``.

    Example:
        >>> sched = lr_schedule(0.1, 0.02, steps=5)
        >>> [round(float(sched(i)), 4) for i in range(6)]
        [0.1, 0.0883, 0.06, 0.0317, 0.02, 0.02]
    """
    _check_lr(lr, "learning rate")
    _check_lr(lr_final, "final learning rate")
    if steps < 0:
        raise ValueError(f"steps: expected a non-negative integer, got {steps}")
    return optax.cosine_decay_schedule(float(lr), max(int(steps) - 1, 1), lr_final / lr)


def _check_lr(lr, what: str = "learning rate") -> None:
    if not (lr > 0 and math.isfinite(lr)):
        raise ValueError(f"{what}: expected a positive number, got {lr}")


# ------------------------------------------------------------------------------ records
@dataclasses.dataclass
class AdamState:
    """Where an optimisation stands: unconstrained point, optax state, steps done."""

    z: jax.Array
    opt_state: object
    step: int = 0


@dataclasses.dataclass
class OptRun:
    """Outcome of :meth:`Adam.run`.

    Attributes:
        history: one dict per evaluated point (see :func:`history_entry`).
        state: the state after the last update (resume from it).
        status: ``"converged"``, ``"max_steps"`` or ``"interrupted"``.
        best: the best history entry (or None if no lap qualified).
    """

    history: list
    state: AdamState
    status: str
    best: dict | None


def is_valid_lap(entry: dict) -> bool:
    """A history entry whose lap counts for the best result."""
    return (
        bool(entry.get("completed", True))
        and not entry.get("off_track", False)
        and not entry.get("spun", False)
        and not entry.get("non_finite", False)
        and not entry.get("diverged", False)
        and math.isfinite(entry["cost"])
    )


def best_entry(history: list) -> dict | None:
    """Lowest-cost valid entry of a history (:func:`is_valid_lap`), or None."""
    valid = [h for h in history if is_valid_lap(h)]
    return min(valid, key=lambda h: h["cost"]) if valid else None


def history_entry(
    step: int, space: Space, x, cost, summary: dict, grad, wall_s: float, lr: float | None = None
) -> dict:
    """A JSON-ready record of one evaluated point (``grad`` is dcost/dx)."""
    summary = {k: np.asarray(v) for k, v in summary.items()}
    grad = np.asarray(grad, dtype=float)
    entry = {
        "step": int(step),
        "params": space.floats(x),
        "cost": float(cost),
    }
    for k, v in summary.items():
        if k == "cost":
            continue
        if k in _FLAGS:
            entry[k] = bool(v)
        elif k.startswith("cost_"):
            entry.setdefault("costs", {})[k[5:]] = finite_or_none(v, None)
        else:
            entry[k] = finite_or_none(v, None)
    entry["grad"] = {n: finite_or_none(g, None) for n, g in zip(space.names, grad, strict=True)}
    entry["grad_finite"] = bool(np.all(np.isfinite(grad)))
    if lr is not None:
        entry["lr"] = float(lr)
    entry["wall_s"] = round(float(wall_s), 3)
    return entry


# ------------------------------------------------------------------------------ optimiser
class Adam:
    """Adam on the box of ``space``, minimising ``loss(x, *args) -> (cost, summary)``.

    Args:
        loss: pure cost function; ``summary`` a dict of scalars (may be empty).
        space: the parameters and their bounds.
        lr: default learning rate in unconstrained (logit) units: Adam moves each ``z`` by
            about ``lr`` per step, whatever the gradient's scale (the rate actually used is
            the one in the state, see :meth:`set_lr`).
        grad_mode: ``"reverse"`` or ``"forward"`` (:func:`make_value_and_grad`).
        value_and_grad: optional ready-made ``f(x, *args) -> ((cost, summary), dcost/dx)``
            replacing the one built from ``loss`` and ``grad_mode`` (e.g.
            :meth:`optimise.problem.LapProblem.value_and_grad`).

    Attributes:
        optimizer: ``optax.chain(zero_non_finite(), inject_hyperparams(adam)(lr))``.
    """

    def __init__(
        self,
        loss: Callable,
        space: Space,
        lr: float = 0.1,
        grad_mode: str = "reverse",
        value_and_grad: Callable | None = None,
    ):
        _check_lr(lr)
        self.space = space
        self.lr = float(lr)
        self.grad_mode = grad_mode
        self.optimizer = optax.chain(
            zero_non_finite(), optax.inject_hyperparams(optax.adam)(learning_rate=self.lr)
        )
        vg = make_value_and_grad(loss, grad_mode) if value_and_grad is None else value_and_grad

        def evaluate(z, *args):
            # x(z) and the pull-back of a gradient in x to z, both by autodiff of the map
            x, pullback = jax.vjp(space.from_unconstrained, z)
            (cost, summary), g_x = vg(x, *args)
            (g_z,) = pullback(jnp.asarray(g_x, dtype=x.dtype))
            return cost, summary, x, g_x, g_z

        def update(z, opt_state, *args):
            cost, summary, x, g_x, g_z = evaluate(z, *args)
            updates, opt_state = self.optimizer.update(g_z, opt_state, z)
            return optax.apply_updates(z, updates), opt_state, x, cost, summary, g_x

        self._evaluate = jax.jit(evaluate)
        self._update = jax.jit(update)

    def evaluate(self, z, args: tuple = ()):
        """``(cost, summary, x, dcost/dx, dcost/dz)`` at the unconstrained point ``z``; the
        last is the gradient the optimiser is given (before the finite-gradient guard)."""
        return self._evaluate(jnp.asarray(z), *args)

    # ------------------------------------------------------------------ state
    def init(self, x0) -> AdamState:
        """State at concrete box values ``x0`` (checked against the box)."""
        x0 = self.space.check(x0)
        z = self.space.to_unconstrained(x0)
        return AdamState(z=z, opt_state=self.optimizer.init(z), step=0)

    def set_lr(self, state: AdamState, lr: float) -> AdamState:
        """The same state with another learning rate (no recompilation)."""
        _check_lr(lr)
        old = jnp.asarray(optax.tree_utils.tree_get(state.opt_state, "learning_rate"))
        opt_state = optax.tree_utils.tree_set(
            state.opt_state, learning_rate=jnp.asarray(lr, dtype=old.dtype)
        )
        return dataclasses.replace(state, opt_state=opt_state)

    @staticmethod
    def current_lr(state: AdamState) -> float:
        """The learning rate stored in ``state``."""
        return float(optax.tree_utils.tree_get(state.opt_state, "learning_rate"))

    @staticmethod
    def found_non_finite(state: AdamState) -> bool:
        """Whether the finite-gradient guard zeroed a component in the last update."""
        return bool(optax.tree_utils.tree_get(state.opt_state, "found_non_finite"))

    def state_to_json(self, state: AdamState) -> dict:
        """JSON-ready optimiser state (exact float64 round trip through ``repr``)."""
        leaves = jax.tree_util.tree_leaves(state.opt_state)
        return {
            "optimiser": "optax.chain(zero_non_finite, inject_hyperparams(adam))",
            "step": int(state.step),
            "z": [float(v) for v in np.asarray(state.z, dtype=float)],
            "x": self.space.floats(self.space.from_unconstrained(state.z)),
            "opt_state_leaves": [np.asarray(leaf).tolist() for leaf in leaves],
            "opt_state_dtypes": [str(np.asarray(leaf).dtype) for leaf in leaves],
        }

    def state_from_json(self, data: dict) -> AdamState:
        """Inverse of :meth:`state_to_json`; ``ValueError`` if it does not fit this space.

        Also reads the state of an older results file, written before the finite-gradient
        guard had a state (the guard's leaves are then its initial ones).
        """
        try:
            z = np.asarray(data["z"], dtype=float)
            step = int(data["step"])
            leaves_in = list(data["opt_state_leaves"])
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"optimiser state: missing or malformed field ({err})") from None
        if z.shape != (self.space.size,):
            raise ValueError(
                f"optimiser state: {z.size} parameters stored, this run has {self.space.size} "
                f"({', '.join(self.space.names)})"
            )
        template = self.optimizer.init(jnp.asarray(z))
        t_leaves, treedef = jax.tree_util.tree_flatten(template)
        guard_leaves = jax.tree_util.tree_leaves(template[0])
        if len(leaves_in) == len(t_leaves) - len(guard_leaves):
            leaves_in = [np.asarray(v).tolist() for v in guard_leaves] + leaves_in
        if len(t_leaves) != len(leaves_in):
            raise ValueError("optimiser state: does not match an Adam state of this space")
        leaves = []
        for t, v in zip(t_leaves, leaves_in, strict=True):
            arr = np.asarray(v, dtype=np.asarray(t).dtype)
            if arr.shape != np.shape(t):
                raise ValueError("optimiser state: a stored array has the wrong shape")
            leaves.append(jnp.asarray(arr))
        opt_state = jax.tree_util.tree_unflatten(treedef, leaves)
        return AdamState(z=jnp.asarray(z), opt_state=opt_state, step=step)

    # ------------------------------------------------------------------ loop
    def step(self, state: AdamState, args: tuple):
        """One update: returns (new state, x evaluated, cost, summary, gradient at x)."""
        z, opt_state, x, cost, summary, g = self._update(state.z, state.opt_state, *args)
        jax.block_until_ready(z)
        return AdamState(z=z, opt_state=opt_state, step=state.step + 1), x, cost, summary, g

    def run(
        self,
        args: tuple,
        steps: int,
        state: AdamState,
        *,
        tol: float = 1e-4,
        patience: int = 3,
        history: list | None = None,
        on_step: Callable | None = None,
        progress: bool = True,
        label: str = "",
        lr_schedule: Callable | None = None,
    ) -> OptRun:
        """Up to ``steps`` updates from ``state``.

        Args:
            args: the extra arguments of ``loss`` (e.g. ``(car, driver, limits)``).
            steps: maximum number of updates (each evaluates one point).
            state: the starting state (:meth:`init` or a resumed one).
            tol: relative cost change below which a step counts as converged.
            patience: that many consecutive converged steps stop the run.
            history: earlier history to continue (its convergence streak is not carried).
            on_step: called as ``on_step(run_so_far)`` after every step (e.g. a checkpoint).
            progress: show a tqdm progress bar on stderr.
            label: description of the progress bar.
            lr_schedule: optional ``lr_schedule(i) -> lr`` for the i-th step of this run (e.g.
                :func:`lr_schedule`; set in the optimiser state before the step, no
                recompilation).
        """
        if steps < 0:
            raise ValueError(f"steps: expected a non-negative integer, got {steps}")
        from diffveh.io.output import redraws

        history = list(history or [])
        # a bar on a terminal; one plain line per step in a log file (no \r frames)
        lines = progress and not redraws(sys.stderr)
        bar = tqdm(
            total=steps,
            desc=label.strip() or None,
            unit="step",
            file=sys.stderr,
            disable=not progress or lines,
            dynamic_ncols=True,
        )
        status = "max_steps"
        streak = 0
        prev = None
        try:
            for i in range(steps):
                t0 = time.perf_counter()
                if lr_schedule is not None:
                    state = self.set_lr(state, float(lr_schedule(i)))
                lr_now = self.current_lr(state)
                new_state, x, cost, summary, g = self.step(state, args)
                entry = history_entry(
                    state.step, self.space, x, cost, summary, g, time.perf_counter() - t0, lr_now
                )
                history.append(entry)
                state = new_state
                c = entry["cost"]
                if prev is not None and math.isfinite(c) and math.isfinite(prev):
                    rel = abs(c - prev) / max(abs(prev), 1e-12)
                    streak = streak + 1 if rel < tol else 0
                prev = c
                if progress:
                    best = best_entry(history)
                    lt = entry.get("lap_time")
                    text = f"cost {c:.4f}" + (f" lap {lt:.3f} s" if lt is not None else "")
                    text += "" if is_valid_lap(entry) else " (invalid lap)"
                    text += f" best {best['cost']:.4f}" if best else ""
                    bar.set_postfix_str(text, refresh=False)
                    if lines:
                        print(f"{label}step {i + 1}/{steps}: {text}", file=sys.stderr, flush=True)
                bar.update(1)
                if on_step is not None:
                    on_step(OptRun(history, state, "running", best_entry(history)))
                if streak >= patience:
                    status = "converged"
                    break
        except KeyboardInterrupt:
            status = "interrupted"
        finally:
            bar.close()
        return OptRun(history=history, state=state, status=status, best=best_entry(history))
