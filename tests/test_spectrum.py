"""Operator spectra, stable explicit steps and lattice symbols."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
from interrupting import interrupt_after_ready

import sphkit
from sphkit.integrators import INTEGRATORS, integrator


def dirichlet_1d(n=100, degree=3, h=2.0, kernel="wendland_c4"):
    x = np.linspace(0, 1, n)
    L = sphkit.laplacian(x, x[1], sphkit.kernel(kernel, 1), h=h * x[1], degree=degree)
    A, _ = sphkit.boundary.dirichlet_rows(L, np.zeros(n), [0, n - 1], 0.0)
    return L, A


# --- integrators' stability regions ------------------------------------------------------
@pytest.mark.parametrize(
    ("name", "lam", "expected"),
    [
        ("forward_euler", -1.0, 2.0),
        ("ssp_rk3", -1.0, 2.5127453266183),  # the real root of 1 + z + z^2/2 + z^3/6 = -1
        ("rk4", -1.0, 2.7852935634053),
        ("ssp_rk3", 1j, math.sqrt(3)),  # the imaginary-axis limits
        ("rk4", 1j, 2 * math.sqrt(2)),
        ("forward_euler", 1j, 0.0),  # no step is stable on the imaginary axis
        ("forward_euler", -4.0, 0.5),
    ],
)
def test_largest_stable_steps_are_the_regions_edges(name, lam, expected):
    got = integrator(name).largest_dt(lam)
    assert got == pytest.approx(expected, rel=1e-9, abs=1e-12)
    if expected > 0:  # just inside stays bounded, just outside grows
        R = integrator(name).amplification
        assert abs(R(0.999 * got * lam)) <= 1 + 1e-12
        if "1j" not in repr(lam):
            assert abs(R(1.001 * got * lam)) > 1


def test_implicit_integrators_damp_stiff_modes_as_documented():
    z = -1e6
    assert abs(INTEGRATORS["backward_euler"].amplification(z)) < 1e-5
    assert abs(INTEGRATORS["bdf2"].amplification(z)) < 1e-2
    assert abs(INTEGRATORS["crank_nicolson"].amplification(z)) == pytest.approx(1, abs=1e-5)  # undamped
    for name in ("backward_euler", "crank_nicolson", "bdf2"):
        assert INTEGRATORS[name].largest_dt(-1e9) == math.inf
    # bdf2's amplification solves its characteristic equation
    z = np.array([-0.3 + 0.2j, -5.0])
    r = INTEGRATORS["bdf2"].amplification(z)
    assert np.allclose((1.5 - z) * r**2 - 2 * r + 0.5, 0)


def test_unknown_integrator_is_named():
    with pytest.raises(ValueError, match="integrator must be one of"):
        integrator("leapfrog")


# --- spectrum ----------------------------------------------------------------------------
def test_constraints_give_the_interior_block_and_the_exact_rightmost_eigenvalue():
    L, A = dirichlet_1d()
    spec = sphkit.spectrum(A, constraints=[0, 99])
    block = np.linalg.eigvals(L.toarray()[1:-1, 1:-1])
    assert spec.complete and spec.algorithm == "dense" and len(spec.eigenvalues) == 98
    assert np.sort(spec.eigenvalues.real) == pytest.approx(np.sort(block.real), rel=1e-9, abs=1e-9)
    assert spec.rightmost.real == pytest.approx(-(math.pi**2), rel=1e-3)
    assert len(spec.growing) == 0


def test_arnoldi_agrees_with_the_dense_spectrum():
    _, A = dirichlet_1d()
    dense = sphkit.spectrum(A, constraints=[0, 99])
    sparse = sphkit.spectrum(A, constraints=[0, 99], dense_max=10)
    assert not sparse.complete and sparse.algorithm == "arnoldi"
    assert sparse.radius == pytest.approx(dense.radius, rel=1e-8)
    assert sparse.rightmost.real == pytest.approx(dense.rightmost.real, rel=1e-8)
    assert sparse.stable_dt("rk4") == pytest.approx(dense.stable_dt("rk4"), rel=1e-8)


def test_neumann_constraints_are_eliminated_not_dropped():
    # u' = 0 at both ends: the reduced operator keeps the constant mode (eigenvalue 0)
    n = 60
    x = np.linspace(0, 1, n)
    k = sphkit.kernel("wendland_c4", 1)
    L = sphkit.laplacian(x, x[1], k, h=2 * x[1])
    asm = sphkit.operators.Assembly(x, x[1], k, 3 * x[1])
    N = sphkit.boundary.normal_derivative(asm, [0, n - 1], np.array([[-1.0], [1.0]]), 3)
    A, _ = sphkit.boundary.neumann_rows(L, np.zeros(n), [0, n - 1], N, 0.0)
    spec = sphkit.spectrum(A, constraints=[0, n - 1])
    assert abs(spec.rightmost) < 1e-8 * spec.radius
    assert spec.eigenvalues[1].real == pytest.approx(-(math.pi**2), rel=2e-3)  # cos(pi x)
    # the shift-invert search steps off the null space by itself
    sparse = sphkit.spectrum(A, constraints=[0, n - 1], dense_max=10)
    assert sparse.shift > 0 and abs(sparse.rightmost) < 1e-6 * sparse.radius


def test_growing_modes_of_high_degree_operators_are_reported():
    _, A = dirichlet_1d(degree=5, h=3.0)
    spec = sphkit.spectrum(A, constraints=[0, 99])
    assert len(spec.growing) > 0 and spec.rightmost.real > 10
    assert spec.stable_dt("forward_euler") > 0  # the limit rests on the decaying modes


def test_spectrum_refuses_bad_input():
    with pytest.raises(ValueError, match="square"):
        sphkit.spectrum(np.ones((3, 4)))
    with pytest.raises(ValueError, match="non-finite"):
        sphkit.spectrum(np.array([[1.0, np.nan], [0.0, 1.0]]))
    with pytest.raises(TypeError, match="constraints must be integer"):
        sphkit.spectrum(np.eye(3), constraints=[0.5])
    with pytest.raises(ValueError, match="constraints must be rows"):
        sphkit.spectrum(np.eye(3), constraints=[3])
    with pytest.raises(ValueError, match="every row"):
        sphkit.spectrum(np.eye(2), constraints=[0, 1])
    with pytest.raises(ValueError, match="k must be"):
        sphkit.spectrum(np.eye(2), k=0)
    with pytest.raises(sphkit.SingularSystemError, match="A_CC"):
        sphkit.spectrum(sp.csr_array(np.array([[1.0, 1.0], [1.0, 0.0]])), constraints=[1])


# --- lattice symbols ---------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kernel", "degree", "h"), [("wendland_c4", 3, 2.0), ("wendland_c4", 5, 2.5), ("bump", 3, 2.0)]
)
def test_symbol_is_the_spectrum_of_the_periodic_lattice_operator(kernel, degree, h):
    # the periodic operator on N lattice points is circulant: its eigenvalues are S(2 pi k / N) / dx^2
    n = 64
    x = np.arange(n) / n
    dx = 1 / n
    L = sphkit.laplacian(x, dx, sphkit.kernel(kernel, 1), h=h * dx, degree=degree, periodic=1.0)
    eig = np.sort(np.linalg.eigvals(L.toarray()).real * dx**2)
    sym = sphkit.stencil_symbol(kernel, degree, h, 1)
    theta = 2 * np.pi * np.arange(n) / n
    expected = np.cos(np.outer(theta, sym.offsets[:, 0])) @ sym.weights
    assert eig == pytest.approx(np.sort(expected), abs=1e-9)


def test_symbol_is_minus_theta_squared_to_the_stencils_order():
    for degree in (3, 5):
        sym = sphkit.stencil_symbol("wendland_c6", degree, 3.0, 1)
        theta = sym.theta[0]
        small = (theta > 0) & (theta < 0.3)
        err = np.abs(sym.values[small] + theta[small] ** 2)
        # error ~ C theta^(degree + 1): its log-slope against theta is about degree + 1
        slope = np.polyfit(np.log(theta[small]), np.log(err), 1)[0]
        assert slope == pytest.approx(degree + 1, abs=0.3)


def test_symbol_flags_the_stencils_that_amplify_modes():
    assert not sphkit.stencil_symbol("wendland_c4", 5, 2.5, 1).stable  # positive at theta = pi
    assert not sphkit.stencil_symbol("bump", 3, 1.3, 2).stable
    good = sphkit.stencil_symbol("wendland_c4", 3, 2.0, 2)
    assert good.stable and good.values.shape == (129, 129) and good.checkerboard < 0
    bad = sphkit.stencil_symbol("wendland_c4", 5, 2.5, 1)
    assert bad.largest == pytest.approx(bad.checkerboard) and bad.at == (pytest.approx(math.pi),)
    with pytest.raises(ValueError, match="dim"):
        sphkit.stencil_symbol("wendland_c4", 3, 2.0, 4)
    with pytest.raises(TypeError, match="kernel"):
        sphkit.stencil_symbol(sphkit.kernel("wendland_c4", 2), 3, 2.0, 1)


def test_advection_symbol_is_i_b_theta_and_neutral():
    sym = sphkit.stencil_symbol("wendland_c4", 3, 2.0, 1, a=0.0, b=2.0)
    theta = sym.theta[0]
    small = theta < 0.2
    assert np.iscomplexobj(sym.values)
    assert sym.values.imag[small] == pytest.approx(2 * theta[small], rel=1e-3, abs=1e-12)
    assert np.abs(sym.values.real).max() < 1e-12 and sym.stable  # a centred stencil neither grows nor damps
    with_diffusion = sphkit.stencil_symbol("wendland_c4", 3, 2.0, 2, a=1.0, b=[1.0, 0.5])
    assert with_diffusion.values.shape == (129, 257) and with_diffusion.stable
    # the Laplacian's real part, the advection's imaginary part
    plain = sphkit.stencil_symbol("wendland_c4", 3, 2.0, 2)
    assert with_diffusion.values[:, 128:].real == pytest.approx(plain.values, abs=1e-12)


def test_the_sparse_spectrum_finds_a_growing_mode_far_from_its_shift():
    """The undamped degree-5 operator on 800 particles (h = 3 dx) has its rightmost eigenvalue
    at about +5040: neither near the shift-invert's 0 nor among the largest magnitudes, so the
    sparse path finds it by its search for the largest real parts."""
    n = 800
    x = np.linspace(0, 1, n)
    dx = x[1] - x[0]
    L = sphkit.laplacian(x, np.full(n, dx), sphkit.kernel("wendland_c4", 1), 3 * dx, form="corrected", degree=5)
    dense = sphkit.spectrum(L, constraints=[0, n - 1])
    sparse = sphkit.spectrum(L, constraints=[0, n - 1], dense_max=100)
    assert dense.complete and not sparse.complete and sparse.rightmost_found
    assert dense.rightmost.real > 1000
    assert sparse.rightmost.real == pytest.approx(dense.rightmost.real, rel=1e-6)
    assert len(sparse.growing) >= 1


def test_ctrl_c_stops_a_long_dense_spectrum():
    """A complete spectrum of 2000 rows (seconds of LAPACK) stops within half a second of
    SIGINT with KeyboardInterrupt, and the process stays usable (its exit waits for the
    abandoned eigensolve, which cannot stop)."""
    script = """
        import signal, numpy as np
        import sphkit
        signal.signal(signal.SIGINT, signal.default_int_handler)  # background jobs start with it ignored
        A = np.random.default_rng(0).standard_normal((2000, 2000))
        print("ready", flush=True)
        try:
            sphkit.spectrum(A)
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            print(sphkit.spectrum(np.diag([-1.0, -2.0])).eigenvalues.real.tolist() == [-1.0, -2.0], flush=True)
        """
    out, elapsed = interrupt_after_ready(script, wait=0.5, until="interrupted")
    assert out == ["interrupted", "True"]
    assert elapsed < 0.5, f"took {elapsed:.2f} s to stop"
