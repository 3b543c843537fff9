"""Calls that run on a worker thread when the system cannot start one: a child process, once its
thread pools are up, lowers RLIMIT_NPROC below its own count of threads, so that every new
thread fails with EAGAIN, and makes the calls. The Rust worker of cancellable calls
(``run_interruptible``: a kernel evaluation, a neighbour search, particle generation) and the
dense spectrum's Python worker then run on the calling thread and give the same results; a faer
solve (``run_abandonable``) is a MemoryError saying that no worker thread could start, and so is
a boundary value solve or a time run that needs one. Never a panic, an abort or a hang.

RLIMIT_NPROC does not bind root: a child running as root drops to the unprivileged uid and gid
65534 (``nobody``) first, after its imports (the interpreter may live where that uid cannot
read)."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

import sphkit

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"),
    reason="RLIMIT_NPROC counts a user's threads on Linux only (macOS counts processes; Windows has none)",
)

#: points of the kernel evaluation: 7.5 ms of estimated work, past the 5 ms from which a call
#: runs on a worker thread
KERNEL_POINTS = 3_000_000
#: particles of the neighbour search (8 ms estimated)
SEARCH_POINTS = 100_000
#: rows of the dense spectrum: past spectra.DENSE_WORKER_MIN, from which it runs on a worker
SPECTRUM_ROWS = 400
#: grid side of the 2D Laplacian solved by sparse LU on a worker
SOLVE_SIDE = 200

CHILD = textwrap.dedent(
    """
    import hashlib, json, os, resource, sys, threading
    import numpy as np
    import scipy.sparse as sp
    import sphkit

    def digest(*arrays):
        return hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes() for a in arrays)).hexdigest()

    def laplacian(n):
        return sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csr")

    kernel_points, search_points, spectrum_rows, solve_side = map(int, sys.argv[1:5])
    kernel = sphkit.kernel("wendland_c2", dim=3)
    r = np.linspace(0.0, 2.5, kernel_points)
    x = np.random.default_rng(0).random((search_points, 2))
    grid = sp.kronsum(laplacian(solve_side), laplacian(solve_side), format="csr")
    # every pool the calls use started, on the worker-thread paths: the parallel pool, numpy's
    # BLAS threads, the imports the calls make on first use
    kernel.w(r, 1.0)
    sphkit.neighbours(x, 0.01)
    sphkit.spectrum(laplacian(spectrum_rows))
    sphkit.solve(grid, np.ones(grid.shape[0]), solver="sparse_lu")
    from sphkit import geometry
    from sphkit.bvp import Condition, Method, Problem
    disc = geometry.Disc([0.0, 0.0], 1.0)
    u = lambda p: p[:, 0] ** 2 + p[:, 1]  # lap u = 2
    ut = lambda p, t: np.exp(-t) * u(p)
    steady = Problem(2, disc, rhs=lambda p: 2.0 + 0 * p[:, 0], boundary={"outer": Condition("dirichlet", u)}, exact=u)
    heat = Problem(
        2, disc, rhs=lambda p, t: -ut(p, t) - 2 * np.exp(-t), boundary={"outer": Condition("dirichlet", ut)},
        exact=ut, initial=u,
    )

    def pipelines():
        # particle generation, a boundary value solve and a time run, each whole
        done = {"particles": digest(geometry.generate_particles(disc, 0.05).points)}
        for name, run in (
            ("bvp", lambda: sphkit.solve_bvp(steady, Method(spacing=0.05), estimate=False)),
            ("evolve", lambda: sphkit.evolve(heat, Method(spacing=0.05), 0.1, dt=0.02, estimate=False)),
        ):
            try:
                done[name] = {"max error": run().errors["max"]}
            except MemoryError as exc:
                done[name] = f"MemoryError: {exc}"
        return done

    pipelines()

    if os.getuid() == 0:
        os.setgroups([])
        os.setgid(65534)
        os.setuid(65534)
    resource.setrlimit(resource.RLIMIT_NPROC, (0, 0))
    out = {"uid": os.getuid()}
    try:
        threading.Thread(target=lambda: None).start()
        out["thread"] = "started"
    except RuntimeError as exc:
        out["thread"] = f"refused: {exc}"
    out["kernel"] = digest(kernel.w(r, 1.0))
    pairs = sphkit.neighbours(x, 0.01)
    out["neighbours"] = digest(pairs.indptr, pairs.indices)
    spectrum = sphkit.spectrum(laplacian(spectrum_rows))
    out["spectrum"] = {"algorithm": spectrum.algorithm, "eigenvalues": np.sort(spectrum.eigenvalues.real).tolist()}
    try:
        out["solve"] = digest(sphkit.solve(grid, np.ones(grid.shape[0]), solver="sparse_lu").u)
    except MemoryError as exc:
        out["solve"] = f"MemoryError: {exc}"
    out.update(pipelines())
    print(json.dumps(out))
    """
)


def _digest(*arrays) -> str:
    return hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes() for a in arrays)).hexdigest()


def _laplacian(n: int):
    return sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csr")


def test_worker_calls_run_on_the_calling_thread_when_no_thread_can_start():
    """The child's calls under a thread limit against the same calls here (bit for bit) and the
    1D Laplacian's eigenvalues 2 - 2 cos(k pi / (n + 1)); the solve is its result or a
    MemoryError naming the worker thread."""
    env = {
        **os.environ,
        "PYTHONPATH": str(Path(sphkit.__file__).resolve().parent.parent),
        "HOME": "/tmp",
        "TMPDIR": "/tmp",
        "RUST_BACKTRACE": "1",
    }
    sizes = [str(s) for s in (KERNEL_POINTS, SEARCH_POINTS, SPECTRUM_ROWS, SOLVE_SIDE)]
    child = subprocess.run(
        [sys.executable, "-c", CHILD, *sizes], env=env, capture_output=True, text=True, timeout=180, check=False
    )
    assert child.returncode == 0, f"exit {child.returncode}\n{child.stderr[-3000:]}"
    assert "panicked" not in child.stderr and "PanicException" not in child.stderr, child.stderr[-3000:]
    out = json.loads(child.stdout.strip().splitlines()[-1])
    assert out["uid"] != 0, "the child kept root, which RLIMIT_NPROC does not bind"
    assert out["thread"].startswith("refused"), f"the environment let a thread start under RLIMIT_NPROC 0: {out}"

    kernel = sphkit.kernel("wendland_c2", dim=3)
    assert out["kernel"] == _digest(kernel.w(np.linspace(0.0, 2.5, KERNEL_POINTS), 1.0))
    pairs = sphkit.neighbours(np.random.default_rng(0).random((SEARCH_POINTS, 2)), 0.01)
    assert out["neighbours"] == _digest(pairs.indptr, pairs.indices)

    assert out["spectrum"]["algorithm"] == "dense"
    exact = 2 - 2 * np.cos(np.arange(1, SPECTRUM_ROWS + 1) * np.pi / (SPECTRUM_ROWS + 1))
    np.testing.assert_allclose(out["spectrum"]["eigenvalues"], exact, rtol=0, atol=1e-10)

    if out["solve"].startswith("MemoryError"):
        assert "could not start a worker thread" in out["solve"], out["solve"]
    else:
        grid = sp.kronsum(_laplacian(SOLVE_SIDE), _laplacian(SOLVE_SIDE), format="csr")
        assert out["solve"] == _digest(sphkit.solve(grid, np.ones(grid.shape[0]), solver="sparse_lu").u)

    from sphkit import geometry

    assert out["particles"] == _digest(geometry.generate_particles(geometry.Disc([0.0, 0.0], 1.0), 0.05).points)
    for name in ("bvp", "evolve"):  # a result as accurate as a whole run gives, or the MemoryError
        if isinstance(out[name], str):
            assert out[name].startswith("MemoryError") and "worker thread" in out[name], out[name]
        else:
            assert out[name]["max error"] < 1e-3, out
