"""sphkit.solve and sphkit.factorise against scipy.sparse.linalg.spsolve and numpy.linalg."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from hypothesis import given
from hypothesis import strategies as st
from interrupting import interrupt_after_ready

import sphkit
from sphkit.linalg import DENSE_MAX_N, DIRECT_SOLVERS, SOLVERS

CONCRETE = ("sparse_lu", "dense_lu")


def dominant(n: int, density: float, seed: int, symmetric: bool = False) -> sp.csr_array:
    """A random strictly diagonally dominant sparse matrix (well conditioned), optionally SPD."""
    rng = np.random.default_rng(seed)
    off = sp.random_array((n, n), density=density, rng=rng, data_sampler=lambda size: rng.uniform(-1, 1, size))
    if symmetric:
        off = off + off.T
    off = sp.csr_array(off)
    off.setdiag(0)
    off.eliminate_zeros()
    row_sums = np.asarray(abs(off).sum(axis=1)).ravel()
    return sp.csr_array(off + sp.diags_array(row_sums + rng.uniform(0.5, 2.0, n)))


def laplacian_1d(n: int) -> sp.csr_array:
    return sp.csr_array(sp.diags_array([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], offsets=[-1, 0, 1]))


def exact_condition(A) -> float:
    return float(np.linalg.cond(A.toarray() if sp.issparse(A) else A, 1))


@given(
    n=st.integers(1, 120),
    density=st.floats(0.0, 0.2),
    seed=st.integers(0, 2**32 - 1),
    method=st.sampled_from(DIRECT_SOLVERS[:3]),
)
def test_matches_spsolve_on_random_dominant_systems(n, density, seed, method):
    A = dominant(n, density, seed)
    b = np.random.default_rng(seed + 1).normal(size=n)
    got = sphkit.solve(A, b, solver=method)
    ref = spla.spsolve(sp.csc_array(A), b)
    np.testing.assert_allclose(got.u, np.atleast_1d(ref), rtol=1e-10, atol=1e-12)
    assert got.backward_error < 1e-13
    if method != "auto":
        assert got.solver == method
    else:  # dense when tiny; else a band LU for a band (a diagonal one too), else the sparse LU
        assert got.solver in (("dense_lu",) if n <= DENSE_MAX_N else ("band_lu", "sparse_lu"))
    exact = exact_condition(A)
    assert exact / 10 <= got.condition <= exact * (1 + 1e-8)


@given(n=st.integers(2, 80), density=st.floats(0.0, 0.2), seed=st.integers(0, 2**32 - 1))
def test_cholesky_on_spd_matches_numpy(n, density, seed):
    A = dominant(n, density, seed, symmetric=True)  # symmetric + diagonally dominant => SPD
    b = np.random.default_rng(seed).normal(size=n)
    got = sphkit.solve(A, b, solver="cholesky")
    np.testing.assert_allclose(got.u, np.linalg.solve(A.toarray(), b), rtol=1e-10, atol=1e-12)
    assert got.solver == "cholesky"
    exact = exact_condition(A)
    assert exact / 10 <= got.condition <= exact * (1 + 1e-8)


@pytest.mark.parametrize("method", DIRECT_SOLVERS)
def test_large_laplacian_every_method(method):
    n = 2000
    A = laplacian_1d(n)
    x_true = np.sin(np.linspace(0, 3, n)) + 1
    got = sphkit.solve(A, A @ x_true, solver=method)
    # kappa_1 ~ n^2 / 2 = 2e6, so about 10 digits survive
    np.testing.assert_allclose(got.u, x_true, rtol=1e-8)
    exact = exact_condition(A)
    assert exact / 3 <= got.condition <= exact * (1 + 1e-8)
    assert set(got.times) == {"factorisation", "solve", "condition", "backward_error"}
    assert all(t >= 0 for t in got.times.values())


@pytest.mark.parametrize("method", DIRECT_SOLVERS)
def test_several_right_hand_sides(method):
    A = dominant(150, 0.05, 3, symmetric=True)
    B = np.random.default_rng(0).normal(size=(150, 4))
    got = sphkit.solve(A, B, solver=method)
    assert got.u.shape == (150, 4)
    np.testing.assert_allclose(got.u, np.linalg.solve(A.toarray(), B), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("fmt", ["csr", "csc", "coo", "lil", "dense", "matrix"])
def test_every_input_format(fmt):
    A = dominant(40, 0.1, 5)
    b = np.arange(40.0)
    ref = np.linalg.solve(A.toarray(), b)
    if fmt == "dense":
        M = A.toarray()
    elif fmt == "matrix":
        M = sp.csr_matrix(A).astype(np.float32)
    else:
        M = A.asformat(fmt)
    np.testing.assert_allclose(sphkit.solve(M, b).u, ref, rtol=1e-5 if fmt == "matrix" else 1e-12)


def test_duplicates_and_unsorted_indices_are_summed():
    # COO with duplicate (0, 0) entries and rows given out of order
    rows = np.array([1, 0, 0, 1, 0])
    cols = np.array([1, 0, 1, 0, 0])
    vals = np.array([3.0, 1.0, 1.0, 1.0, 2.0])
    A = sp.coo_array((vals, (rows, cols)), shape=(2, 2))
    dense = np.array([[3.0, 1.0], [1.0, 3.0]])
    for method in SOLVERS:
        np.testing.assert_allclose(sphkit.solve(A, [1.0, 2.0], solver=method).u, np.linalg.solve(dense, [1.0, 2.0]))


def test_int32_indices_and_unsorted_csr():
    A = dominant(30, 0.2, 8)
    A.indices = A.indices.astype(np.int32)
    A.indptr = A.indptr.astype(np.int32)
    # reverse each row's entries
    for i in range(30):
        s = slice(A.indptr[i], A.indptr[i + 1])
        A.indices[s] = A.indices[s][::-1].copy()
        A.data[s] = A.data[s][::-1].copy()
    A.has_sorted_indices = False
    b = np.ones(30)
    np.testing.assert_allclose(sphkit.solve(A, b, solver="sparse_lu").u, np.linalg.solve(A.toarray(), b))


def test_cholesky_rejects_non_spd_with_a_clear_error():
    indefinite = laplacian_1d(10).tolil()
    indefinite[4, 4] = -2.0
    with pytest.raises(ValueError, match="positive definite"):
        sphkit.solve(indefinite, np.ones(10), solver="cholesky")
    nonsymmetric = dominant(10, 0.3, 1)
    with pytest.raises(ValueError, match="symmetric"):
        sphkit.solve(nonsymmetric, np.ones(10), solver="cholesky")


def _zero_row(n):
    A = laplacian_1d(n).tolil()
    A[3, :] = 0
    return A


def _duplicate_rows(n):
    A = laplacian_1d(n).tolil()
    A[4, :] = A[3, :]
    return A


def _neumann(n):
    A = laplacian_1d(n).tolil()
    A[0, 0] = A[n - 1, n - 1] = 1.0  # rows sum to zero: constants are in the null space
    return A


def _structural(n):
    # columns 0 and 1 are only non-zero in row 0: structurally rank-deficient
    A = sp.lil_array((n, n))
    A[0, 0] = A[0, 1] = 1.0
    for i in range(1, n):
        A[i, i] = 1.0
    A[1, 1] = 0.0
    A[1, 2] = 1.0
    return A


@pytest.mark.parametrize("make", [_zero_row, _duplicate_rows, _neumann, _structural])
@pytest.mark.parametrize("method", DIRECT_SOLVERS[:3])
@pytest.mark.parametrize("n", [10, 300])
def test_singular_systems_raise(make, method, n):
    with pytest.raises(sphkit.SingularSystemError, match="boundary conditions"):
        sphkit.solve(make(n), np.ones(n), solver=method)


def test_singular_system_error_is_a_sphkit_error():
    assert issubclass(sphkit.SingularSystemError, sphkit.SphkitError)


def test_nearly_singular_is_reported_by_the_condition_limit():
    n = 50
    A = laplacian_1d(n).toarray()
    A[4] = A[3] * (1 + 1e-17) + 1e-18  # equal up to rounding
    with pytest.raises(sphkit.SingularSystemError, match="condition|non-finite|pivot"):
        sphkit.solve(A, np.ones(n))


@pytest.mark.parametrize(
    ("A", "b", "error", "match"),
    [
        (np.ones((3, 4)), np.ones(3), ValueError, "square"),
        (sp.csr_array(np.eye(3)), np.ones(4), ValueError, "3 rows"),
        (np.eye(3), np.ones((3, 0)), ValueError, "at least one column"),
        (np.eye(3), np.ones((3, 1, 1)), ValueError, "shape"),
        (np.array([[1.0, np.nan], [0.0, 1.0]]), np.ones(2), ValueError, "A has non-finite"),
        (sp.csr_array(np.array([[1.0, np.inf], [0.0, 1.0]])), np.ones(2), ValueError, r"entry \(0, 1\) is inf"),
        (np.eye(2), np.array([1.0, np.nan]), ValueError, "b has non-finite"),
        (np.eye(2) + 0j, np.ones(2), TypeError, "real"),
        (np.ones(3), np.ones(3), ValueError, "2-D"),
        (np.zeros((0, 0)), np.ones(0), ValueError, "at least one row"),
        ("matrix", np.ones(2), TypeError, "A must"),
        (np.eye(2), ["a", "b"], TypeError, "b must"),
    ],
)
def test_bad_input(A, b, error, match):
    with pytest.raises(error, match=match):
        sphkit.solve(A, b)


def test_unknown_solver_lists_the_choices_and_the_old_spelling_names_the_new():
    with pytest.raises(ValueError, match="sparse_lu"):
        sphkit.solve(np.eye(2), np.ones(2), solver="qr")
    with pytest.raises(TypeError, match="solver"):
        sphkit.solve(np.eye(2), np.ones(2), solver=1)
    with pytest.raises(TypeError, match=r"solve\(method=...\) is now solve\(solver=...\)"):
        sphkit.solve(np.eye(2), np.ones(2), method="dense_lu")
    with pytest.raises(TypeError, match=r"factorise\(method=...\) is now factorise\(solver=...\)"):
        sphkit.factorise(np.eye(2), method="dense_lu")


def test_native_rejects_bad_csr_without_panicking():
    from sphkit import _native

    b = np.ones((1, 2))
    with pytest.raises(ValueError, match="indices"):
        _native.solve(2, (np.array([0, 1, 2]), np.array([0, 5]), np.ones(2)), b, "auto")
    with pytest.raises(ValueError, match="indptr"):
        _native.solve(2, (np.array([0, -1, 2]), np.array([0, 1]), np.ones(2)), b, "auto")
    with pytest.raises(ValueError, match="indptr"):
        _native.solve(2, (np.array([0, 2]), np.array([0, 1]), np.ones(2)), b, "auto")
    with pytest.raises(ValueError, match="rhs"):
        _native.solve(2, (np.array([0, 1, 2]), np.array([0, 1]), np.ones(2)), np.ones((1, 3)), "auto")
    f = _native.Factorisation(2, (np.array([0, 1, 2]), np.array([0, 1]), np.ones(2)), "auto")
    with pytest.raises(ValueError, match="x"):  # the size of rhs, the wrong shape: no panic
        f.backward_error(np.ones((2, 1)), np.ones((1, 2)))


def test_factorisation_reuse_and_refactorise():
    A = dominant(500, 0.01, 2)
    f = sphkit.factorise(A, solver="sparse_lu")
    assert f.solver == "sparse_lu" and f.n == 500
    B = np.random.default_rng(1).normal(size=(500, 3))
    np.testing.assert_allclose(f.solve(B), spla.spsolve(sp.csc_array(A), B), rtol=1e-10, atol=1e-12)
    exact = exact_condition(A)
    assert exact / 10 <= f.condition() <= exact * (1 + 1e-8)
    A2 = A.copy()
    A2.data = A2.data * np.linspace(1, 2, A2.nnz)
    f.refactorise(A2)
    np.testing.assert_allclose(f.solve(B[:, 0]), np.linalg.solve(A2.toarray(), B[:, 0]), rtol=1e-10, atol=1e-12)
    with pytest.raises(ValueError, match="pattern"):
        f.refactorise(dominant(500, 0.01, 3))
    with pytest.raises(ValueError, match="order"):
        f.refactorise(dominant(400, 0.01, 3))


@pytest.mark.parametrize("kernel", ["auto", "simplicial", "supernodal"])
def test_lu_kernels_agree(kernel):
    m = 30
    T = sp.diags_array([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], offsets=[-1, 0, 1])
    A = sp.csr_array(
        sp.kron(T, sp.eye_array(m)) + sp.kron(sp.eye_array(m), T) + sp.diags_array(np.linspace(0, 1, m * m))
    )
    b = np.ones(m * m)
    f = sphkit.factorise(A, solver="sparse_lu", lu_kernel=kernel)
    np.testing.assert_allclose(f.solve(b), spla.spsolve(sp.csc_array(A), b), rtol=1e-10)


def test_factorisation_on_singular_dense_raises():
    with pytest.raises(sphkit.SingularSystemError):
        sphkit.factorise(np.ones((3, 3)), solver="dense_lu")


def grid_poisson(m: int, shift: float = 0.0) -> sp.csr_array:
    """The 2D 5-point matrix on an m x m grid plus a varying diagonal (structurally symmetric,
    not banded in the sense of ``ordering="auto"``)."""
    T = sp.diags_array([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], offsets=[-1, 0, 1])
    eye = sp.eye_array(m)
    return sp.csr_array(sp.kron(T, eye) + sp.kron(eye, T) + sp.diags_array(np.linspace(shift, 1 + shift, m * m)))


@pytest.mark.parametrize("kernel", ["auto", "simplicial", "supernodal"])
def test_refactorise_equals_a_fresh_factorisation_and_keeps_its_ordering(kernel):
    # the time loop's matrices: I - dt L on one pattern, new dt each step
    L = grid_poisson(24)
    eye = sp.eye_array(L.shape[0], format="csr")
    step = lambda dt: sp.csr_array(eye + dt * L)  # noqa: E731
    b = np.random.default_rng(4).normal(size=L.shape[0])
    f = sphkit.factorise(step(0.1), solver="sparse_lu", lu_kernel=kernel, ordering="amd")
    assert f.ordering == "amd" and isinstance(f.fill, int) and f.fill >= L.nnz
    for dt in (0.05, 0.2, 0.05):
        f.refactorise(step(dt))
        fresh = sphkit.factorise(step(dt), solver="sparse_lu", lu_kernel=kernel, ordering="amd")
        assert f.ordering == "amd" and f.lu_kernel == fresh.lu_kernel
        np.testing.assert_allclose(f.solve(b), fresh.solve(b), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(step(dt) @ f.solve(b), b, rtol=1e-10, atol=1e-12)
    bad = step(0.1)
    bad.data[3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        f.refactorise(bad)
    assert sphkit.factorise(np.eye(3), solver="dense_lu").fill is None


def test_amd_ordering_is_named_and_agrees_with_colamd():
    A = grid_poisson(30)
    b = np.random.default_rng(5).normal(size=A.shape[0])
    assert "amd" in sphkit.linalg.ORDERINGS
    amd = sphkit.solve(A, b, solver="sparse_lu", ordering="amd")
    colamd = sphkit.solve(A, b, solver="sparse_lu", ordering="colamd")
    assert (amd.ordering, colamd.ordering) == ("amd", "colamd")
    np.testing.assert_allclose(amd.u, colamd.u, rtol=1e-12, atol=1e-14)
    assert amd.backward_error < 1e-15
    # auto keeps COLAMD on a structurally symmetric, non-banded pattern: AMD on A + A^T loses
    # at scale with faer's LU, whose storage is bounded by A^T A (docs/solve.md)
    assert sphkit.solve(A, b, solver="sparse_lu").ordering == "colamd"
    assert sphkit.factorise(A, solver="sparse_lu").ordering == "colamd"
    # non-symmetric pattern: AMD still orders A + A^T, and the solve is still right
    N = dominant(400, 0.01, 6)
    x = sphkit.solve(N, np.ones(400), solver="sparse_lu", ordering="amd")
    np.testing.assert_allclose(N @ x.u, np.ones(400), rtol=1e-10)


def test_a_tiny_but_regular_matrix_is_told_to_be_scaled():
    with pytest.raises(sphkit.SingularSystemError, match="every entry is tiny") as info:
        sphkit.solve(np.eye(3) * 1e-310, np.full(3, 1e-310), solver="dense_lu")
    assert "2**600" in str(info.value)
    scaled = sphkit.solve(np.eye(3) * 1e-310 * 2.0**600, np.full(3, 1e-310) * 2.0**600, solver="dense_lu")
    assert scaled.u == pytest.approx(np.ones(3), rel=1e-12)  # following the advice works
    with pytest.raises(sphkit.SingularSystemError) as singular:  # a singular matrix gets no such hint
        sphkit.solve(np.zeros((2, 2)) + np.array([[1.0, 1.0], [1.0, 1.0]]), np.ones(2), solver="dense_lu")
    assert "tiny" not in str(singular.value)


#: the start of a child's script: Python's SIGINT handler back (background jobs start with it
#: ignored) and A, the 3D 7-point Laplacian on m^3 points (m = 33: 36k unknowns, seconds of LU)
LAPLACIAN_3D = """
        import numpy as np, scipy.sparse as sp, signal, sphkit
        signal.signal(signal.SIGINT, signal.default_int_handler)
        m = {m}
        T = sp.diags_array([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], offsets=[-1, 0, 1])
        I = sp.eye_array(m)
        A = sp.csr_array(sp.kron(sp.kron(T, I), I) + sp.kron(sp.kron(I, T), I) + sp.kron(sp.kron(I, I), T))
"""


@pytest.mark.parametrize("call", ["sphkit.solve(A, np.ones(m**3), solver='sparse_lu')", "sphkit.factorise(A)"])
def test_ctrl_c_returns_at_once_from_a_long_factorisation(call):
    """faer's factorisation cannot stop part-way: it runs on a worker that owns its inputs, and
    SIGINT returns KeyboardInterrupt at once (the worker finishes in the background)."""
    script = (
        LAPLACIAN_3D.format(m=35)
        + f"""
        print("ready", flush=True)
        try:
            {call}
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            print(sphkit.solve(A[:100, :100], np.ones(100)).backward_error < 1e-14, flush=True)
        """
    )
    out, elapsed = interrupt_after_ready(script)
    print(f"stopped {elapsed:.3f} s after SIGINT")
    assert out == ["interrupted", "True"]
    assert elapsed < 2.0, f"took {elapsed:.2f} s to stop"


def test_ctrl_c_returns_at_once_from_a_long_refactorisation_and_the_next_call_waits_for_it():
    """An abandoned refactorisation finishes in the background; the next call on the same
    Factorisation waits for it and sees the new values."""
    script = (
        LAPLACIAN_3D.format(m=33)
        + """
        F = sphkit.factorise(A)
        B = sp.csr_array(A * 2.0)
        import time
        print("ready", flush=True)
        t0 = time.perf_counter()
        try:
            F.refactorise(B)
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
        print(time.perf_counter() - t0, flush=True)  # about the 1 s before SIGINT: not the whole refactorisation
        b = np.ones(m**3)
        x = F.solve(b)  # waits for the refactorisation of B
        print(bool(np.abs(B @ x - b).max() < 1e-8 * np.abs(b).max()), flush=True)
        """
    )
    out, _ = interrupt_after_ready(script, timeout=120.0)
    assert out[0] == "interrupted" and out[2] == "True"
    assert float(out[1]) < 1.5, f"the refactorisation returned {float(out[1]):.2f} s after it started"


def test_an_address_space_limit_too_small_for_faers_products_is_a_memory_error():
    """faer's dense products reserve twice the L3 cache of address space per thread (960 MiB on
    the development VM), and a refused reservation aborted the process: under ulimit -v 2 GB a
    300 x 300 dense solve ended in SIGABRT. It is now a MemoryError naming the cause, or (with a
    small L3 cache) a correct solve; with room for the buffers it solves."""
    import subprocess
    import sys

    code = (
        "import resource, sys\n"
        "resource.setrlimit(resource.RLIMIT_AS, (int(sys.argv[1]) << 20, resource.RLIM_INFINITY))\n"
        "import numpy as np, sphkit\n"
        "A = np.random.default_rng(0).random((300, 300)) + 300 * np.eye(300)\n"
        "try:\n"
        "    print('ok', sphkit.solve(A, np.ones(300), solver='dense_lu').backward_error < 1e-14)\n"
        "except MemoryError as e:\n"
        "    print('MemoryError', e)\n"
    )
    for limit in (2000, 8000):
        out = subprocess.run([sys.executable, "-c", code, str(limit)], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr[-500:]
        said = out.stdout.strip()
        assert said == "ok True" or (limit == 2000 and "address-space limit (ulimit -v)" in said), said


def test_the_factorisations_are_the_same_bits_on_any_thread_count():
    """The sparse LU (faer's parallel supernodal kernel at this size) and the dense LU, with
    their condition estimates and backward errors, in fresh processes on 1, 2 and 3 threads."""
    import os
    import subprocess
    import sys

    code = """
import hashlib, numpy as np, scipy.sparse as sp, sphkit
rng = np.random.default_rng(0)
p = rng.uniform(0, 1, (20000, 2))
L = sphkit.laplacian(p, 1 / 20000, sphkit.kernel("wendland_c4", 2), 0.02)
b = rng.uniform(-1, 1, 20000)
s = sphkit.solve(sp.csr_array(L + 1000 * sp.eye_array(20000)), b, solver="sparse_lu")
d = sphkit.solve(rng.uniform(-1, 1, (900, 900)) + 30 * np.eye(900), b[:900], solver="dense_lu")
parts = [s.u, d.u, np.array([s.condition, s.backward_error, d.condition, d.backward_error])]
print(s.solver, hashlib.sha256(b"".join(a.tobytes() for a in parts)).hexdigest())
"""
    digests = {
        t: subprocess.run(
            [sys.executable, "-c", code],
            env={**os.environ, "RAYON_NUM_THREADS": t},
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        for t in ("1", "2", "3")
    }
    assert digests["1"].startswith("sparse_lu ")
    assert digests["1"] == digests["2"] == digests["3"], digests
