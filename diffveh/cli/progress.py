"""Progress of a long command on stderr: a tqdm bar over its phases (load, compile, simulate,
write), with the elapsed time and what is running now.

On a terminal the bar redraws in place; when stderr is not a terminal (a log file, CI, a
test's captured output) tqdm is off and each phase is one plain line instead, so logs stay
readable. A lap is one fused XLA program, so its phases, not its time steps, are what a
progress display can honestly show without a host callback inside the loop.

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
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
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
