"""Child processes of the graph (layer: application): stopping them all, politely first."""

from __future__ import annotations

import subprocess


def stop_all(procs, timeout: float = 10.0) -> None:
    """SIGTERM every process, then wait up to ``timeout`` s for each and SIGKILL what is left
    (a node that ignores SIGTERM must not hold up a test or a shutdown)."""
    procs = list(procs)
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
