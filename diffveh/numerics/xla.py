"""The XLA flags diffveh runs with: one source for the command line, scripts, notebooks, tests.

On the CPU backend XLA runs a small ``while`` loop (the jacking fixed point inside every time
step) as a separate thunk unless its body is below a byte threshold; raising the threshold
runs it inline, which makes a lap about 1.5x faster (docs/performance.md). The flag must be in
``XLA_FLAGS`` before the first JAX computation of the process (XLA reads it when the backend
starts), so call :func:`configure` first thing.

Example:
    >>> env = {}
    >>> configure(env)
    '--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000'
    >>> configure({"XLA_FLAGS": "--xla_backend_extra_options=mine"})  # the user's own wins
    '--xla_backend_extra_options=mine'
"""

from __future__ import annotations

import os
from collections.abc import Mapping, MutableMapping

#: The option diffveh sets, and its value.
OPTION = "--xla_backend_extra_options"
VALUE = "xla_cpu_small_while_loop_byte_threshold=1000000000"
FLAG = f"{OPTION}={VALUE}"


def configure(environ: MutableMapping[str, str] | None = None) -> str:
    """Add :data:`FLAG` to ``XLA_FLAGS`` (unless the variable already sets ``OPTION``, which is
    then left as the user wrote it); returns the resulting value.

    Args:
        environ: the environment to change (default ``os.environ``).
    """
    env = os.environ if environ is None else environ
    current = env.get("XLA_FLAGS", "")
    if OPTION not in current:
        env["XLA_FLAGS"] = f"{current} {FLAG}".strip()
    return env["XLA_FLAGS"]


#: Compiler options for programs that run once per input and for milliseconds (track
#: processing, :mod:`diffveh.driving.centreline`): XLA's backend (LLVM) optimisation level 0.
#: It halves their compilation and leaves their run time at a few milliseconds; the results
#: agree with the default level's to a few units in the last place (tests/test_track.py
#: checks 1e-12). Not for the lap, the rigs or the envelope: they run long enough that the
#: default level's faster code pays for its compilation (docs/performance.md, "Brief programs
#: at XLA's optimisation level 0", has the measurements).
BRIEF_PROGRAM_OPTIONS = {"xla_backend_optimization_level": 0}


#: The XLA option that gives the CPU backend several host devices.
DEVICES_OPTION = "--xla_force_host_platform_device_count"


def host_devices(n: int, environ: MutableMapping[str, str] | None = None) -> str:
    """Ask for ``n`` host (CPU) devices in ``XLA_FLAGS`` unless it already names a count;
    returns the resulting value. The command line's batched commands (``sweep``) take one
    device per core, so the batch is split over the cores (docs/performance.md); a single
    lap is faster on one device, so the other commands do not.

    Example:
        >>> host_devices(2, {})
        '--xla_force_host_platform_device_count=2'
        >>> host_devices(2, {"XLA_FLAGS": "--xla_force_host_platform_device_count=4"})
        '--xla_force_host_platform_device_count=4'
    """
    env = os.environ if environ is None else environ
    current = env.get("XLA_FLAGS", "")
    if DEVICES_OPTION not in current:
        env["XLA_FLAGS"] = f"{current} {DEVICES_OPTION}={max(1, int(n))}".strip()
    return env["XLA_FLAGS"]


#: Values of ``DIFFVEH_CACHE_DIR`` that turn the persistent compilation cache off.
CACHE_OFF = ("", "0", "off", "none", "no", "false")


def cache_dir(environ: Mapping[str, str] | None = None) -> str | None:
    """The folder of the command line's persistent compilation cache, or None when it is off.

    ``DIFFVEH_CACHE_DIR`` names it (one of :data:`CACHE_OFF` turns it off); by default it is
    ``$XDG_CACHE_HOME/diffveh/jax`` (``~/.cache/diffveh/jax``).

    Example:
        >>> cache_dir({"DIFFVEH_CACHE_DIR": "off"}) is None
        True
        >>> cache_dir({"XDG_CACHE_HOME": "/tmp/c"})
        '/tmp/c/diffveh/jax'
    """
    env = os.environ if environ is None else environ
    if "DIFFVEH_CACHE_DIR" in env:
        value = env["DIFFVEH_CACHE_DIR"]
        return None if value.strip().lower() in CACHE_OFF else os.path.expanduser(value)
    base = env.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "diffveh", "jax")


def enable_cache(environ: Mapping[str, str] | None = None) -> str | None:
    """Turn on JAX's persistent compilation cache in :func:`cache_dir` (the command line's
    default: a second run of the same command loads its programs instead of compiling them).
    A folder that cannot be created leaves the cache off. Returns the folder or None."""
    folder = cache_dir(environ)
    if folder is None:
        return None
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError:
        return None
    if not os.access(folder, os.W_OK):
        return None
    import jax

    jax.config.update("jax_compilation_cache_dir", folder)
    # every lap piece and helper program, not only the slow ones
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
    return folder


#: The XLA flags diffveh itself sets or documents (``XLA_FLAGS`` holding only these is not
#: checked further).
KNOWN_OPTIONS = (OPTION, DEVICES_OPTION)


def check_flags(environ: Mapping[str, str] | None = None, *, timeout_s: float = 120.0) -> None:
    """Refuse an ``XLA_FLAGS`` that XLA would end the process over, before it does.

    XLA parses ``XLA_FLAGS`` when its backend starts and, on a flag it does not know, prints a
    fatal log line and exits (status 1): no message a user can act on, nothing kept. Each
    word must be ``--name`` or ``--name=value``; a flag other than :data:`KNOWN_OPTIONS` is
    tried in a child process (about 2 s, only then), whose complaint becomes the message.

    Raises:
        ValueError: naming ``XLA_FLAGS``, the word or XLA's complaint, and what is expected.

    Example:
        >>> check_flags({"XLA_FLAGS": "--xla_force_host_platform_device_count=2"})
        >>> try:
        ...     check_flags({"XLA_FLAGS": "force_devices=2"})
        ... except ValueError as err:
        ...     print(err)
        XLA_FLAGS: 'force_devices=2' is not an XLA flag; expected words like --name=value
    """
    env = os.environ if environ is None else environ
    words = env.get("XLA_FLAGS", "").split()
    for word in words:
        if not word.startswith("--") or len(word) < 3:
            raise ValueError(
                f"XLA_FLAGS: {word!r} is not an XLA flag; expected words like --name=value"
            )
    if all(word.split("=", 1)[0] in KNOWN_OPTIONS for word in words):
        return
    import subprocess
    import sys

    probe = "import jax; jax.devices()"
    try:
        run = subprocess.run(
            [sys.executable, "-c", probe],
            env=dict(env),
            capture_output=True,
            text=True,
            timeout=timeout_s,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired):
        return  # cannot tell; XLA itself will say
    if run.returncode == 0:
        return
    lines = [line for line in run.stderr.splitlines() if "XLA_FLAGS" in line]
    said = (lines or run.stderr.strip().splitlines() or ["XLA did not start"])[-1]
    said = said.split("] ", 1)[-1].strip()  # drop the log line's prefix
    raise ValueError(f"XLA_FLAGS: {said}; correct or remove it (XLA_FLAGS={env['XLA_FLAGS']!r})")
