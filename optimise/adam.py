"""Adam (optax) on a bounded parameter box, one jitted update step, history and best result.

The optimiser works on the unconstrained vector ``z`` of :class:`~optimise.space.Space`
(``x = lo + (hi - lo) sigmoid(z)``), so the parameters can never leave their box. One update
is one jitted function ``(z, opt_state, *args) -> (z', opt_state', cost, summary, dcost/dx)``:
the cost and its gradient at ``x(z)`` (reverse or forward mode), the chain rule through the
sigmoid, and the optax Adam update. The learning rate lives in the optimiser state
(``optax.inject_hyperparams``), so changing it, or resuming with another one, does not
recompile. A non-finite gradient component is replaced by zero (that step moves the other
components only) and flagged in the history.

:meth:`Adam.run` loops over steps with a progress bar on stderr (cost, lap time, best so far),
stops early when the relative cost change stays below ``tol`` for ``patience`` consecutive
steps, keeps a history (one entry per evaluated point: parameters, cost terms, lap figures,
gradient) and the best entry: the lowest cost among completed laps that stayed on track,
did not spin and stayed finite. Ctrl-C (``KeyboardInterrupt``) ends the loop cleanly with
``status = "interrupted"`` and everything evaluated so far; the caller decides what to write.

Example:
    >>> adam = Adam(problem.loss, problem.space, lr=0.1)
    >>> state = adam.init(x0)
    >>> run = adam.run((car, driver, limits), steps=30, state=state)
    >>> run.best["params"]
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from optimise.space import Space

#: Fields of the summary dict reported per step (those present are kept).
_FLAGS = ("completed", "off_track", "spun", "non_finite")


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
        and math.isfinite(entry["cost"])
    )


def best_entry(history: list) -> dict | None:
    """Lowest-cost valid entry of a history (:func:`is_valid_lap`), or None."""
    valid = [h for h in history if is_valid_lap(h)]
    return min(valid, key=lambda h: h["cost"]) if valid else None


def _num(v):
    v = float(v)
    return v if math.isfinite(v) else None


def history_entry(
    step: int, space: Space, x, cost, summary: dict, grad, wall_s: float, lr: float | None = None
) -> dict:
    """A JSON-ready record of one evaluated point."""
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
            entry.setdefault("costs", {})[k[5:]] = _num(v)
        else:
            entry[k] = _num(v)
    entry["grad"] = {n: _num(g) for n, g in zip(space.names, grad, strict=True)}
    entry["grad_finite"] = bool(np.all(np.isfinite(grad)))
    if lr is not None:
        entry["lr"] = float(lr)
    entry["wall_s"] = round(float(wall_s), 3)
    return entry


class ProgressBar:
    """A one-line progress bar on stderr (rewritten in place on a terminal)."""

    def __init__(self, total: int, label: str = "", stream=None, width: int = 24):
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()

    def update(self, done: int, text: str) -> None:
        frac = min(max(done / self.total, 0.0), 1.0)
        fill = round(frac * self.width)
        bar = "#" * fill + "." * (self.width - fill)
        elapsed = time.perf_counter() - self.t0
        line = f"{self.label}[{bar}] {done}/{self.total} {text} ({elapsed:.0f} s)"
        if self.tty:
            self.stream.write("\r" + line + "\033[K")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


class Adam:
    """Adam on the box of ``space``, minimising ``loss(x, *args) -> (cost, summary)``.

    Args:
        loss: pure cost function; ``summary`` a dict of scalars (may be empty).
        space: the parameters and their bounds.
        lr: default learning rate in unconstrained (logit) units: Adam moves each ``z`` by
            about ``lr`` per step, whatever the gradient's scale (the rate actually used is
            the one in the state, see :meth:`set_lr`).
        grad_mode: ``"reverse"`` or ``"forward"`` (see :class:`~optimise.problem.LapProblem`).
        value_and_grad: optional ready-made ``f(x, *args) -> ((cost, summary), grad)``
            replacing the one built from ``loss`` and ``grad_mode``.
    """

    def __init__(
        self,
        loss: Callable,
        space: Space,
        lr: float = 0.1,
        grad_mode: str = "reverse",
        value_and_grad: Callable | None = None,
    ):
        if not (lr > 0 and math.isfinite(lr)):
            raise ValueError(f"learning rate: expected a positive number, got {lr}")
        self.space = space
        self.lr = float(lr)
        self.grad_mode = grad_mode
        self.optimizer = optax.inject_hyperparams(optax.adam)(learning_rate=self.lr)
        if value_and_grad is None:
            if grad_mode == "reverse":
                value_and_grad = jax.value_and_grad(loss, has_aux=True)
            elif grad_mode == "forward":

                def value_and_grad(x, *args):
                    def f(xx):
                        c, aux = loss(xx, *args)
                        return c, (c, aux)

                    g, (c, aux) = jax.jacfwd(f, has_aux=True)(x)
                    return (c, aux), g

            else:
                raise ValueError(f"gradient mode {grad_mode!r}: expected reverse or forward")
        vg = value_and_grad

        def update(z, opt_state, *args):
            x = space.from_unconstrained(z)
            (cost, summary), g_x = vg(x, *args)
            # chain rule through the sigmoid: dx/dz = (hi - lo) s (1 - s)
            s = jax.nn.sigmoid(z)
            width = jnp.asarray(space.hi) - jnp.asarray(space.lo)
            g_z = g_x * width * s * (1.0 - s)
            g_z = jnp.where(jnp.isfinite(g_z), g_z, 0.0)
            updates, opt_state = self.optimizer.update(g_z, opt_state, z)
            return optax.apply_updates(z, updates), opt_state, x, cost, summary, g_x

        self._update = jax.jit(update)

    # ------------------------------------------------------------------ state
    def init(self, x0) -> AdamState:
        """State at concrete box values ``x0`` (checked against the box)."""
        x0 = self.space.check(x0)
        z = self.space.to_unconstrained(x0)
        return AdamState(z=z, opt_state=self.optimizer.init(z), step=0)

    def set_lr(self, state: AdamState, lr: float) -> AdamState:
        """The same state with another learning rate (no recompilation)."""
        if not (lr > 0 and math.isfinite(lr)):
            raise ValueError(f"learning rate: expected a positive number, got {lr}")
        hp = dict(state.opt_state.hyperparams)
        hp["learning_rate"] = jnp.asarray(lr, dtype=jnp.asarray(hp["learning_rate"]).dtype)
        opt_state = state.opt_state._replace(hyperparams=hp)
        return dataclasses.replace(state, opt_state=opt_state)

    @staticmethod
    def current_lr(state: AdamState) -> float:
        """The learning rate stored in ``state``."""
        return float(state.opt_state.hyperparams["learning_rate"])

    def state_to_json(self, state: AdamState) -> dict:
        """JSON-ready optimiser state (exact float64 round trip through ``repr``)."""
        leaves = jax.tree_util.tree_leaves(state.opt_state)
        return {
            "optimiser": "optax.adam (inject_hyperparams)",
            "step": int(state.step),
            "z": [float(v) for v in np.asarray(state.z, dtype=float)],
            "x": self.space.floats(self.space.from_unconstrained(state.z)),
            "opt_state_leaves": [np.asarray(leaf).tolist() for leaf in leaves],
            "opt_state_dtypes": [str(np.asarray(leaf).dtype) for leaf in leaves],
        }

    def state_from_json(self, data: dict) -> AdamState:
        """Inverse of :meth:`state_to_json`; ``ValueError`` if it does not fit this space."""
        try:
            z = np.asarray(data["z"], dtype=float)
            step = int(data["step"])
            leaves_in = data["opt_state_leaves"]
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"optimiser state: missing or malformed field ({err})") from None
        if z.shape != (self.space.size,):
            raise ValueError(
                f"optimiser state: {z.size} parameters stored, this run has {self.space.size} "
                f"({', '.join(self.space.names)})"
            )
        template = self.optimizer.init(jnp.asarray(z))
        t_leaves, treedef = jax.tree_util.tree_flatten(template)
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
        progress: bool | ProgressBar = True,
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
            progress: show a progress bar on stderr (or pass one).
            label: prefix of the progress line.
            lr_schedule: optional ``lr_schedule(i) -> lr`` for the i-th step of this run (set
                in the optimiser state before the step; no recompilation).
        """
        if steps < 0:
            raise ValueError(f"steps: expected a non-negative integer, got {steps}")
        history = list(history or [])
        bar = None
        if progress is True:
            bar = ProgressBar(steps, label)
        elif isinstance(progress, ProgressBar):
            bar = progress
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
                if bar is not None:
                    best = best_entry(history)
                    lt = entry.get("lap_time")
                    flags = "" if is_valid_lap(entry) else " (invalid lap)"
                    text = f"cost {c:.4f}" + (f" lap {lt:.3f} s" if lt is not None else "")
                    text += flags + (f" best {best['cost']:.4f}" if best else "")
                    bar.update(i + 1, text)
                if on_step is not None:
                    on_step(OptRun(history, state, "running", best_entry(history)))
                if streak >= patience:
                    status = "converged"
                    break
        except KeyboardInterrupt:
            status = "interrupted"
        finally:
            if bar is not None:
                bar.close()
        return OptRun(history=history, state=state, status=status, best=best_entry(history))
