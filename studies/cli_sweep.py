"""``diffveh sweep ... --json`` run as a user runs it (a child process of the command line),
for the studies that measure the command line rather than the library call."""

from __future__ import annotations

import json
import subprocess
import sys


def cli_sweep(*argv: str):
    """The parsed JSON of ``diffveh sweep *argv --json`` (a list of laps, or of setups with
    ``--seeds``); ``subprocess.CalledProcessError`` if the command fails."""
    cmd = [sys.executable, "-m", "diffveh.cli", "sweep", *argv, "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)
