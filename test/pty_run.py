"""Run a command with its stderr on a pseudo-terminal, as a user's shell would (for the progress-bar tests)."""

from __future__ import annotations

import os
import pty
import select
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_on_pty(argv: list[str], timeout: float = 120.0) -> tuple[int, str, str]:
    """Run ``argv`` with stderr on a pseudo-terminal (stdout piped); return (exit code, stdout, what the terminal got)."""
    master, slave = pty.openpty()
    p = subprocess.Popen([sys.executable, "-m", *argv], stdout=subprocess.PIPE, stderr=slave, cwd=ROOT)
    os.close(slave)
    got = b""
    end = time.monotonic() + timeout
    try:
        while time.monotonic() < end:
            ready, _, _ = select.select([master], [], [], 0.2)
            if ready:
                try:
                    chunk = os.read(master, 65536)
                except OSError:  # the child closed the terminal
                    break
                if not chunk:
                    break
                got += chunk
            elif p.poll() is not None:
                break
        out = p.communicate(timeout=max(1.0, end - time.monotonic()))[0]
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        os.close(master)
    return p.returncode, out.decode(), got.decode(errors="replace")
