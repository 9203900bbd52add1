"""Worker processes that end with their parent.

A `ProcessPoolExecutor` worker busy with a long unit keeps running when its parent is killed (SIGKILL
leaves no chance to shut the pool down): two such workers of a killed ``--workers 2`` run held 290 MB
each. `exit_with_parent` is a pool initializer that prevents this:

- on Linux it asks the kernel for SIGKILL when the parent dies (``prctl(PR_SET_PDEATHSIG)``), which ends
  the worker even inside compiled code that holds the GIL;
- elsewhere (and as a backstop) a daemon thread polls the parent's pid once a second and exits.

Usage: ``ProcessPoolExecutor(n, initializer=exit_with_parent, initargs=(os.getpid(),))``, or `pool(n)`.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor

PR_SET_PDEATHSIG = 1  # linux/prctl.h
POLL_S = 1.0


def _watch(parent: int) -> None:
    while True:
        if os.getppid() != parent:
            os._exit(1)
        time.sleep(POLL_S)


def exit_with_parent(parent: int) -> None:
    """Pool initializer: end this worker when process ``parent`` (the pool's owner) ends."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    # the parent may have died before prctl took effect: the signal is then never sent
    if os.getppid() != parent:
        os._exit(1)
    threading.Thread(target=_watch, args=(parent,), name="exit_with_parent", daemon=True).start()


def pool(workers: int) -> ProcessPoolExecutor:
    """A `ProcessPoolExecutor` of ``workers`` processes that end with this one."""
    return ProcessPoolExecutor(workers, initializer=exit_with_parent, initargs=(os.getpid(),))
