"""manip.jit: a kernel's first call compiles it holding the machine-wide lock, once."""
import fcntl
import threading

import numba

from manip import jit


def test_first_call_compiles_holding_the_lock_and_once():
    @numba.njit
    def add(a, b):
        return a + b

    out = []
    with open(jit.LOCK, "a") as held:  # another process compiling
        fcntl.flock(held, fcntl.LOCK_EX)
        caller = threading.Thread(target=lambda: out.append(jit.call(add, 1, 2)))
        caller.start()
        caller.join(0.5)
        assert caller.is_alive() and not add.signatures  # it waits for the lock before compiling
    caller.join(60)
    assert out == [3] and len(add.signatures) == 1  # the call ran what was compiled under the lock
    assert jit.call(add, 1.5, 2.0) == 3.5 and len(add.signatures) == 2  # a new type: straight to numba
