"""Progress of a long command on stderr: a tqdm bar over its phases (load, compile, simulate,
write), with the elapsed time and what is running now.

On a terminal the bar redraws in place; when stderr is not a terminal (a log file, CI, a
test's captured output) tqdm is off and each phase is one plain line instead, so logs stay
readable. A lap runs in chunks (:mod:`diffveh.sim.chunked`), so its integrator steps get a
bar of their own with the rate and the time left (:func:`steps_bar`). Before a run starts,
:func:`check_budget` refuses one estimated to take too long or too much memory.

Example:
    >>> import io
    >>> out = io.StringIO()
    >>> with Phases("lap", 3, stream=out) as ph:
    ...     ph.start("compiling")
    ...     ph.start("simulating")
    >>> print(out.getvalue().strip())
    lap: compiling
    lap: simulating
"""

from __future__ import annotations

import sys

from tqdm.auto import tqdm

from diffveh.io.output import redraws


class Phases:
    """A bar of ``total`` phases named ``desc`` (stderr by default).

    Args:
        desc: what runs (``"lap"``, ``"steady state"``).
        total: the number of phases.
        stream: where to write (default ``sys.stderr``).
        enabled: None (default): a bar on a terminal, plain lines otherwise; False: silent.
    """

    def __init__(self, desc: str, total: int, stream=None, enabled: bool | None = None):
        self.desc = desc
        self.stream = sys.stderr if stream is None else stream
        self.silent = enabled is False
        tty = redraws(self.stream)
        self.bar = None
        if enabled is not False and (enabled or tty):
            self.bar = tqdm(
                total=total,
                desc=desc,
                file=self.stream,
                bar_format="{desc}: {n_fmt}/{total_fmt} phases [{elapsed}] {postfix}",
                leave=True,
            )
        self._running = False

    def start(self, what: str) -> None:
        """End the running phase (if any) and start ``what``."""
        if self.bar is not None:
            if self._running:
                self.bar.update(1)
            self.bar.set_postfix_str(what)
        elif not self.silent:
            print(f"{self.desc}: {what}", file=self.stream, flush=True)
        self._running = True

    def close(self) -> None:
        if self.bar is not None:
            if self._running:
                self.bar.update(1)
            self.bar.close()
        self._running = False

    def __enter__(self) -> Phases:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def steps_bar(desc: str, total: int, stream=None):
    """A tqdm bar of ``total`` integrator steps (rate, time left) on a terminal; a disabled
    one otherwise (the phase lines say enough in a log)."""
    stream = sys.stderr if stream is None else stream
    tty = redraws(stream)
    return tqdm(
        total=total,
        desc=desc,
        unit="step",
        unit_scale=True,
        file=stream,
        disable=not tty,
        dynamic_ncols=True,
        leave=False,
    )


#: [s] A run estimated longer than this needs ``--force``.
MAX_SECONDS = 15 * 60
#: Fraction of this machine's physical memory a run may be estimated to need without
#: ``--force``.
MAX_MEMORY_FRACTION = 0.5


def physical_memory_bytes() -> int:
    """This machine's physical memory (0 where the system does not say)."""
    import os

    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 0


def check_budget(what: str, est: dict, force: bool, hint: str) -> None:
    """Refuse (``ValueError``) a run whose estimate (:func:`diffveh.sim.chunked.estimate`;
    an optional ``size`` entry describes it, default its ``steps``) exceeds
    :data:`MAX_SECONDS` or :data:`MAX_MEMORY_FRACTION` of the memory, unless ``force``;
    ``hint`` says how to make it smaller.

    Example:
        >>> check_budget("lap", {"steps": 10, "seconds": 1.0, "bytes": 1e3}, False, "")
        >>> try:
        ...     check_budget("lap", {"steps": 1e9, "seconds": 9e3, "bytes": 1e3}, False, "a")
        ... except ValueError as err:
        ...     print(str(err)[:46])
        lap: 1000000000 steps would take about 150 min
    """
    problems = []
    if est["seconds"] > MAX_SECONDS:
        problems.append(f"would take about {est['seconds'] / 60:.0f} min")
    mem = physical_memory_bytes()
    if mem and est["bytes"] > MAX_MEMORY_FRACTION * mem:
        problems.append(
            f"would need about {est['bytes'] / 1e9:.1f} GB of memory (this machine has "
            f"{mem / 1e9:.0f} GB)"
        )
    if problems and not force:
        size = est.get("size", f"{est['steps']:.0f} steps")
        raise ValueError(
            f"{what}: {size} {' and '.join(problems)} (estimated); {hint}, "
            "or pass --force to run it anyway"
        )


def add_run_size_args(p) -> None:
    """``--dry-run`` and ``--force`` (lap, sweep)."""
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="check every input and print the run's size (steps, time, memory); simulate nothing",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="run even if the estimate says it would take over 15 min or half the memory",
    )


def print_plan(args, raw, track, est) -> int:
    """``--dry-run``: what would run, and its estimated size."""
    from diffveh.io import output

    plan = {
        "status": "dry run",
        "command": args.command,
        "track": raw.name,
        "length_m": round(float(track.length), 2),
        "steps": est["steps"],
        "records": est["records"],
        "estimated_max_s": round(est["seconds"], 1),
        "estimated_memory_bytes": int(est["bytes"]),
        **{k: getattr(args, k) for k in ("plot", "out") if getattr(args, k, None)},
        **({"laps": est["laps"]} if "laps" in est else {}),
    }
    if args.json:
        print(output.dumps(plan))
    else:
        print(
            f"{raw.name}: {plan['length_m']:.0f} m; up to {plan['steps']} steps per lap "
            + (f"x {est['laps']} laps " if "laps" in est else "")
            + f"(about {est['seconds']:.0f} s at most, {est['bytes'] / 1e6:.0f} MB); "
            "inputs are valid (dry run: nothing simulated)"
        )
    return 0
