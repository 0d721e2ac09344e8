"""Ctrl-C (and SIGTERM, SIGHUP) that stops a command within two seconds, even inside a
compiled computation, keeping what is done.

Python delivers SIGINT as ``KeyboardInterrupt`` only when the main thread runs Python code:
while it waits inside XLA (compiling, or a long computation) the interrupt waits too, and
at exit the runtime still waits for the computation. The long runs of the command line are
chunked (:mod:`diffveh.sim.chunked`), so the interrupt lands within a chunk and what is done
is kept; for the rest (compiling, a step that cannot be chunked) a watchdog thread learns of
the signal at once through :func:`signal.set_wakeup_fd` and, if the main thread has not
answered within :data:`GRACE_S`, ends the process with exit status 130. A second Ctrl-C
ends it at once. An interrupt raised where Python ignores exceptions (JAX's garbage
collection callback runs in the main thread while it compiles) ends it at once too.

SIGTERM (what ``timeout``, container stops and batch schedulers send) and SIGHUP (a closed
terminal) are handled the same way: the command stops, keeps its partial result (status
``interrupted``) and exits with the signal's status, ``128 + signal number`` (143 for SIGTERM,
129 for SIGHUP, 130 for Ctrl-C), as a shell reports a process the signal ended.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import socket
import sys
import threading
import time

__all__ = ["GRACE_S", "SAVE_S", "SIGNALS", "Interrupted", "exit_status", "watchdog"]

#: Seconds the main thread has to answer a Ctrl-C (reach Python code) before the process ends.
GRACE_S = 1.5
#: Seconds it then has to write what is done before the process ends anyway.
SAVE_S = 5.0


#: The signals handled like Ctrl-C (where the platform has them).
SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


class Interrupted(KeyboardInterrupt):
    """The ``KeyboardInterrupt`` the handled signals raise; ``signum`` is the signal."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


def exit_status(err: BaseException | None = None) -> int:
    """The exit status for an interrupt: 128 + the signal's number (130 for Ctrl-C).

    Example:
        >>> exit_status(Interrupted(signal.SIGTERM)), exit_status(KeyboardInterrupt())
        (143, 130)
    """
    if err is None:
        return 128 + (_LAST_SIGNAL or signal.SIGINT)
    return 128 + int(getattr(err, "signum", signal.SIGINT))


#: The first handled signal received in the current :func:`watchdog` block (None: none).
_LAST_SIGNAL: int | None = None


class _Watch:
    def __init__(self):
        self.signalled_at: float | None = None
        self.answered = threading.Event()
        self.count = 0
        self.signum: int | None = None


@contextlib.contextmanager
def watchdog():
    """Within this block, Ctrl-C, SIGTERM and SIGHUP raise :class:`Interrupted` (a
    ``KeyboardInterrupt``) when the main thread can take it, and end the process (status
    ``128 + signal``) when it cannot within :data:`GRACE_S`.

    Outside the main thread (an embedding application) it does nothing.
    """
    global _LAST_SIGNAL
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _LAST_SIGNAL = None
    watch = _Watch()
    rsock, wsock = socket.socketpair()
    rsock.setblocking(False)
    wsock.setblocking(False)
    stop = threading.Event()

    def handler(signum, frame):
        # runs in the main thread: it is responsive, so let it unwind and save
        global _LAST_SIGNAL
        if _LAST_SIGNAL is None:
            _LAST_SIGNAL = signum
        watch.answered.set()
        raise Interrupted(signum)

    def watcher():
        while not stop.is_set():
            ready, _, _ = select.select([rsock], [], [], 0.2)
            if not ready:
                continue
            try:
                data = rsock.recv(64)
            except BlockingIOError:
                continue
            got = [b for b in data if b in SIGNALS]
            if not got:
                continue
            watch.count += 1
            if watch.signum is None:
                watch.signum = got[0]
            if watch.count > 1:
                _exit("interrupted again; stopping now")
            watch.signalled_at = time.monotonic()
            if not watch.answered.wait(GRACE_S):
                _exit("interrupted (stopped inside a computation; nothing to keep)", watch.signum)
            # answered: give the main thread time to write what it has, then stop anyway
            if stop.wait(SAVE_S):
                return
            _exit("interrupted (could not finish writing in time)", watch.signum)

    def unraisable(info):
        # the handler's KeyboardInterrupt raised where Python ignores exceptions (a garbage
        # collection callback, as XLA registers one, or a __del__): the main thread will
        # not unwind, and the command would go on as if Ctrl-C had not been pressed
        if isinstance(info.exc_value, KeyboardInterrupt) and watch.answered.is_set():
            _exit("interrupted (stopped inside a computation; nothing to keep)", _LAST_SIGNAL)
        old_unraisable(info)

    old_unraisable = sys.unraisablehook
    sys.unraisablehook = unraisable
    old_handlers = {sig: signal.signal(sig, handler) for sig in SIGNALS}
    old_fd = signal.set_wakeup_fd(wsock.fileno(), warn_on_full_buffer=False)
    thread = threading.Thread(target=watcher, name="diffveh-ctrl-c", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        with contextlib.suppress(OSError):
            wsock.send(b"\0")  # wake the watcher now (not a signal number it acts on)
        signal.set_wakeup_fd(old_fd)
        for sig, old in old_handlers.items():
            signal.signal(sig, old)
        sys.unraisablehook = old_unraisable
        thread.join(timeout=1.0)
        rsock.close()
        wsock.close()


def _exit(message: str, signum: int | None = None) -> None:
    status = 128 + (signum or signal.SIGINT)
    try:
        if signum not in (None, signal.SIGINT):
            message = f"{message} [{signal.Signals(signum).name}]"
        print(f"diffveh: {message}", file=sys.stderr, flush=True)
    finally:
        os._exit(status)
