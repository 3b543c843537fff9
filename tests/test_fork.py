"""A child made by os.fork() (a multiprocessing fork pool's workers) can use sphkit after its
parent used the thread pool: the child inherits the pool but not its threads."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
import scipy.sparse as sp

import sphkit

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork() on this platform")


def _work() -> int:
    """Calls large enough for the parallel path: a neighbour search and an iterative solve."""
    x = np.random.default_rng(0).random((200_000, 2))
    pairs = int(sphkit.neighbours(x, 0.01).indices.size)
    m = 200
    T = sp.diags_array([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], offsets=[-1, 0, 1])
    A = sp.csr_array(sp.kron(T, sp.eye_array(m)) + sp.kron(sp.eye_array(m), T))
    sol = sphkit.solve(A, np.ones(m * m), solver="gmres")
    return pairs + sol.iterations


def test_a_forked_child_runs_what_its_parent_ran():
    expected = _work()  # the parent starts its thread pool
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: report and leave without running the parent's cleanup
        try:
            os.write(write, str(_work()).encode())
        finally:
            os._exit(0)
    os.close(write)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        done, _ = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        time.sleep(0.05)
    else:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        pytest.fail("the forked child hung in a parallel call")
    with os.fdopen(read) as f:
        assert int(f.read()) == expected
