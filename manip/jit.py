"""A compiled kernel's first call in a process, made while holding a lock shared by every process
on the machine, so that processes started together (the test workers, `manip reproduce`'s jobs)
compile a kernel once and the others load it from numba's cache.

From an empty cache each process would otherwise compile scheme 2's epoch (est_epoch, oe_epoch,
external_hold: 1-2 min each here, most of it their shared stages) beside the others. One lock for
all of them: they share those stages, which a second process then loads from the cache rather than
compiling them again. The lock is held for the compile only, never for the kernel's run."""
from __future__ import annotations

import contextlib
import fcntl
import hashlib
import tempfile
from pathlib import Path

# one lock per installed copy of the package (each copy has its own cache)
_COPY = hashlib.sha1(str(Path(__file__).parent).encode()).hexdigest()[:12]
LOCK = Path(tempfile.gettempdir()) / f"manip-compile-{_COPY}.lock"


def call(kernel, *args):
    """kernel(*args) for a numba dispatcher ``kernel``; when nothing of it is compiled in this
    process yet, it is first compiled (or loaded from numba's cache) for these arguments' types
    holding LOCK. Arguments of a type not compiled before go straight to numba."""
    if not kernel.signatures:
        signature = tuple(kernel.typeof_pyval(a) for a in args)
        with contextlib.ExitStack() as stack:  # the lock is released when its file closes
            try:
                fcntl.flock(stack.enter_context(open(LOCK, "a")), fcntl.LOCK_EX)
            except OSError:  # e.g. another user's lock file: compile without it (slower, not wrong)
                pass
            kernel.compile(signature)
    return kernel(*args)
