"""Property-based tests of every kernel in 1, 2 and 3 dimensions."""

import math
from functools import cache

import mpmath as mp
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from interrupting import interrupt_after_ready
from kernel_reference import mass, profile

import sphkit

DIMS = (1, 2, 3)
CASES = [(name, dim) for name in sphkit.KERNELS for dim in DIMS]
# Where some derivative of the profile may jump (in q), the support edge included.
BREAKPOINTS = {
    "gaussian": [3.0],
    "cubic_bspline": [1.0, 2.0],
    "quintic_spline": [1.0, 2.0, 3.0],
    "wendland_c2": [2.0],
    "wendland_c4": [2.0],
    "wendland_c6": [2.0],
    "w_eps": [1.0],
    "bump": [2.0],
}
hs = st.floats(1e-3, 1e3)


@cache
def kern(name, dim, **options):
    return sphkit.kernel(name, dim, **options)


def scale(k, h, order):
    """The size sigma h^(-p-order) of the order-th derivative."""
    return k.sigma * h ** (-k.h_power - order)


def radial_mass(k, h, panels_per_unit=16, points=20):
    """Integral of W over R^dim by composite Gauss-Legendre, panels aligned with breakpoints."""
    x, w = np.polynomial.legendre.leggauss(points)
    n = round(k.support * panels_per_unit)
    edges = np.linspace(0.0, k.support * h, n + 1)
    a, b = edges[:-1, None], edges[1:, None]
    r = (0.5 * (b - a) * x + 0.5 * (a + b)).ravel()
    wr = (0.5 * (b - a) * w).ravel()
    sphere = {1: 2.0, 2: 2.0 * np.pi, 3: 4.0 * np.pi}[k.dim]
    return sphere * np.sum(wr * r ** (k.dim - 1) * k.w(r, h))


# ---------------------------------------------------------------- constants and values


@pytest.mark.parametrize("name,dim", CASES)
def test_sigma_is_unit_mass_constant_to_a_few_ulps(name, dim):
    k = kern(name, dim)
    if name == "gaussian":
        expected = float(mp.pi ** (-mp.mpf(dim) / 2))  # the paper's alpha_d, full-space mass 1
    else:
        expected = float(1 / mass(name, dim))
    assert abs(k.sigma - expected) <= 4 * np.spacing(expected)


@given(q=st.floats(0.0, 3.0), h=hs, data=st.data())
def test_values_match_independent_reference(q, h, data):
    name, dim = data.draw(st.sampled_from(CASES))
    k = kern(name, dim)
    f, support, _ = profile(name, dim)
    assume(q <= support)
    scale = k.sigma * h ** (-k.h_power)
    expected = scale * float(f(mp.mpf(q)))
    # (q * h) / h is q only to an ulp: at the support edge that ulp turns an exact 0 into
    # ~1e-51 (q = 2, h = 823), so values far below the peak are compared absolutely.
    peak = scale * abs(float(f(mp.mpf(0))))
    assert k.w(q * h, h) == pytest.approx(expected, rel=1e-12, abs=1e-14 * peak)


def test_cubic_bspline_is_the_corrected_paper_formula():
    r = np.linspace(0, 2.5, 1001)
    q = r / 0.7
    shape = np.where(q < 1, 2 / 3 - q**2 + q**3 / 2, np.where(q < 2, (2 - q) ** 3 / 6, 0.0))
    for dim, alpha in zip(DIMS, (1 / 0.7, 15 / (7 * np.pi * 0.7**2), 3 / (2 * np.pi * 0.7**3)), strict=False):
        np.testing.assert_allclose(kern("cubic_bspline", dim).w(r, 0.7), alpha * shape, rtol=1e-14, atol=1e-16)


# ---------------------------------------------------------------- normalisation


@pytest.mark.parametrize("name,dim", CASES)
@given(h=st.floats(0.01, 100.0))
def test_unit_mass(name, dim, h):
    k = kern(name, dim)
    expected = 1.0
    if name == "gaussian":  # the cut Gaussian's known mass, not 1
        t = 3.0
        expected = {
            1: math.erf(t),
            2: 1 - math.exp(-t * t),
            3: math.erf(t) - 2 * t * math.exp(-t * t) / math.sqrt(math.pi),
        }[dim]
    assert radial_mass(k, h) == pytest.approx(expected, rel=1e-10)


@pytest.mark.parametrize("dim", DIMS)
def test_renormalised_gaussian_has_unit_mass(dim):
    for t in (2.0, 3.0, 4.5):
        k = sphkit.kernel("gaussian", dim, truncation=t, renormalise=True)
        assert k.support == t
        assert radial_mass(k, 0.37) == pytest.approx(1.0, rel=1e-10)


@pytest.mark.parametrize("dim", DIMS)
def test_w_eps_as_printed_has_mass_four_over_pi_times_profile(dim):
    printed = sphkit.kernel("w_eps", dim, normalisation="paper")
    h = 0.3
    assert printed.w(0.0, h) == pytest.approx(4 / np.pi)  # no h scaling
    profile_mass = {1: np.pi / 2, 2: np.pi * np.log(2), 3: 4 * np.pi - np.pi**2}[dim]
    assert radial_mass(printed, h) == pytest.approx(4 / np.pi * profile_mass * h**dim, rel=1e-10)
    if dim == 1:
        assert radial_mass(printed, 1.0) == pytest.approx(2.0, rel=1e-12)  # NOTES.md: mass 2


# ---------------------------------------------------------------- symmetry, monotonicity, support


def vectors(dim):
    return st.lists(st.floats(-10, 10), min_size=dim, max_size=dim)


@given(data=st.data(), h=st.floats(0.1, 10.0))
def test_gradient_is_odd_and_radial(data, h):
    name, dim = data.draw(st.sampled_from(CASES))
    k = kern(name, dim)
    dx = np.array(data.draw(st.lists(vectors(dim), min_size=1, max_size=20)))
    g = k.gradient(dx, h)
    np.testing.assert_array_equal(k.gradient(-dx, h), -g)
    m = np.abs(dx).max(axis=1, keepdims=True)
    r = (m * np.linalg.norm(dx / np.where(m > 0, m, 1.0), axis=1, keepdims=True)).ravel()  # no subnormal loss
    with np.errstate(invalid="ignore", divide="ignore"):
        expected = np.where(r[:, None] > 0, k.dw(r, h)[:, None] * (dx / r[:, None]), 0.0)
    # the two compute r in different orders (one ulp apart); the bump's W' = d/dr exp(-1/(1-q^2))
    # magnifies a relative change of r by about 2 q^2 / (1 - q^2)^2 near its edge
    q = np.minimum(r / h / k.support, 1 - 1e-3)
    magnify = 1 + 2 * q**2 / (1 - q**2) ** 2 if name == "bump" else np.ones_like(q)
    np.testing.assert_allclose(g, expected, rtol=1e-12 * float(magnify.max()), atol=1e-300)
    # W depends on |x| only: W(x) = W(-x) and W of a rotated copy in 2D
    np.testing.assert_array_equal(k.w(np.linalg.norm(-dx, axis=1), h), k.w(np.linalg.norm(dx, axis=1), h))


@given(data=st.data(), h=hs)
def test_monotone_non_increasing(data, h):
    name, dim = data.draw(st.sampled_from(CASES))
    k = kern(name, dim)
    a, b = sorted(data.draw(st.lists(st.floats(0, k.support), min_size=2, max_size=2)))
    assert k.w(a * h, h) >= k.w(b * h, h)


@given(data=st.data(), h=hs, beyond=st.floats(1e-9, 1e6))
def test_zero_beyond_support(data, h, beyond):
    name, dim = data.draw(st.sampled_from(CASES))
    k = kern(name, dim)
    r = k.support * h * (1 + beyond)
    assume(r > k.support * h)
    for order in range(4):
        assert k.derivative(r, h, order) == 0.0


# ---------------------------------------------------------------- derivatives and continuity


def central_difference(f, r, step):
    """Fourth-order central difference."""
    return (f(r - 2 * step) - 8 * f(r - step) + 8 * f(r + step) - f(r + 2 * step)) / (12 * step)


@pytest.mark.parametrize("order", [1, 2, 3])
@given(data=st.data(), h=st.floats(0.01, 100.0))
def test_derivative_matches_finite_difference_of_the_one_below(order, data, h):
    name, dim = data.draw(st.sampled_from(CASES))
    k = kern(name, dim)
    # The bump's high derivatives are enormous near its edge; test it where a difference resolves them.
    top = 1.6 if name == "bump" else k.support
    q = data.draw(st.floats(0.01, top))
    step = 1e-4
    assume(all(abs(q - b) > 3 * step for b in BREAKPOINTS[name]))
    fd = central_difference(lambda x: k.derivative(x * h, h, order - 1), q, step) / h
    exact = k.derivative(q * h, h, order)
    assert fd == pytest.approx(exact, abs=1e-7 * scale(k, h, order) * 10**order)


def continuous_orders(k):
    if not k.continuous_at_edge:
        return []
    return range(4) if k.smoothness is None else range(min(3, k.smoothness) + 1)


@pytest.mark.parametrize("name,dim", CASES)
def test_continuous_at_breakpoints_and_edge(name, dim):
    k = kern(name, dim)
    h, delta = 0.7, 1e-9
    orders = continuous_orders(k)
    for b in BREAKPOINTS[name]:
        for order in orders:
            left = k.derivative((b - delta) * h, h, order)
            right = k.derivative((b + delta) * h, h, order)
            assert abs(left - right) <= 1e-6 * scale(k, h, order)
    if name == "gaussian":  # documented: the cut jumps by alpha_d exp(-T^2)
        jump = k.w(3 * h, h) - k.w(3 * h * (1 + 1e-15), h)
        assert jump == pytest.approx(k.sigma * h**-dim * np.exp(-9.0), rel=1e-12)
    if name == "w_eps":  # documented: drops from c/2 to 0, W' from -c/(2 eps) to 0
        assert k.w(h, h) == pytest.approx(k.sigma * h**-dim / 2, rel=1e-14)
        assert k.dw(h, h) == pytest.approx(-k.sigma * h ** (-dim - 1) / 2, rel=1e-14)
        assert k.w(h * (1 + 1e-15), h) == 0.0 and k.dw(h * (1 + 1e-15), h) == 0.0


def test_bump_vanishes_with_all_derivatives_at_its_edge():
    k = kern("bump", 1)
    near = k.support * (1 - 1e-3)
    for order in range(4):
        assert abs(k.derivative(near, 1.0, order)) < 1e-100


# ---------------------------------------------------------------- Dirac limit


def lattice_interpolant(k, x0, h, spacing):
    """sum_j V_j f(x_j) W(x0 - x_j, h) on the lattice of the given spacing, f = exp(a . x)."""
    a = np.array([0.7, -0.4, 0.3])[: k.dim]
    reach = int(np.ceil(k.support * h / spacing)) + 1
    base = np.floor(x0 / spacing)
    axes = [(base[i] + np.arange(-reach, reach + 1)) * spacing for i in range(k.dim)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, k.dim)
    r = np.linalg.norm(pts - x0, axis=1)
    approx = spacing**k.dim * np.sum(np.exp(pts @ a) * k.w(r, h))
    return approx, np.exp(x0 @ a)


SMOOTH_CASES = [(n, d) for n, d in CASES if n != "w_eps"]
LATTICE_RATIO = {1: 16, 2: 8, 3: 5}  # h / dx, fine enough that the lattice sum is exact to << h^2


@pytest.mark.parametrize("name,dim", SMOOTH_CASES)
@given(offset=st.lists(st.floats(0, 1), min_size=3, max_size=3))
def test_dirac_limit_is_second_order(name, dim, offset):
    k = sphkit.kernel(name, dim, renormalise=True) if name == "gaussian" else kern(name, dim)
    x0 = np.array(offset[:dim]) * 0.01
    errors = []
    for h in (0.2, 0.1, 0.05):
        approx, exact = lattice_interpolant(k, x0, h, h / LATTICE_RATIO[dim])
        errors.append(abs(approx - exact))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.8) & (orders < 2.2)), orders


def test_w_eps_convolution_is_second_order_but_its_lattice_sum_is_not():
    k = kern("w_eps", 1)
    f = np.exp
    errs, lattice = [], []
    for h in (0.2, 0.1, 0.05):
        x, w = np.polynomial.legendre.leggauss(60)
        r = h * (x + 1) / 2  # Gauss points on [0, h], both sides of the origin
        conv = np.sum(w * h / 2 * k.w(r, h) * (f(r) + f(-r)))
        errs.append(abs(conv - 1.0))
        lattice.append(abs(lattice_interpolant(k, np.zeros(1), h, h / 16)[0] - 1.0))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 1.9) & (orders < 2.1))
    # The edge jump: on a lattice aligned with the support edge the two edge particles carry full
    # weight c/2 where the trapezoid rule gives half, an extra mass c dx / 2 = 1/(16 pi) for
    # h = 16 dx that does not shrink with h.
    assert lattice[-1] == pytest.approx(1 / (16 * np.pi), rel=0.05)
    assert lattice[-1] > 0.8 * lattice[0]


# ---------------------------------------------------------------- input handling


def test_shapes_and_dtypes():
    k = kern("cubic_bspline", 2)
    r = np.linspace(0, 3, 12).reshape(3, 4)
    out = k.w(r, 1.0)
    assert out.shape == (3, 4)
    assert isinstance(k.w(0.5, 1.0), float)
    np.testing.assert_array_equal(k.w(r.astype(np.float32), 1.0), k.w(r.astype(np.float32).astype(float), 1.0))
    np.testing.assert_array_equal(k.w(np.arange(4), 1.0), k.w(np.arange(4.0), 1.0))
    strided = np.linspace(0, 3, 40)[::3]
    np.testing.assert_array_equal(k.w(strided, 1.0), k.w(strided.copy(), 1.0))
    assert k.w(np.empty(0), 1.0).shape == (0,)
    assert k.gradient(np.ones((5, 2))[:, ::-1], 1.0).shape == (5, 2)
    assert kern("w_eps", 1).gradient(np.array([0.5, -0.5]), 1.0).shape == (2,)


def test_large_arrays_are_deterministic():
    k = kern("wendland_c4", 3)
    r = np.random.default_rng(1).uniform(0, 2.5, 300_001)
    whole = k.d2w(r, 1.1)
    pieces = np.concatenate([k.d2w(r[i : i + 1000], 1.1) for i in range(0, r.size, 1000)])
    np.testing.assert_array_equal(whole, pieces)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -1.0, -1e-300])
def test_bad_distances(bad):
    r = np.zeros(100_000)
    r[54_321] = bad
    with pytest.raises(ValueError, match=r"r\[54321\]"):
        kern("gaussian", 1).w(r, 1.0)


@pytest.mark.parametrize("h", [0.0, -1.0, np.nan, np.inf])
def test_bad_h_value(h):
    with pytest.raises(ValueError, match="h must be finite and > 0"):
        kern("gaussian", 1).w(1.0, h)


@pytest.mark.parametrize("h", [np.ones(2), "1", None, True])
def test_bad_h_type(h):
    with pytest.raises(TypeError, match="h must be a real scalar"):
        kern("gaussian", 1).dw(1.0, h)


def test_bad_construction():
    with pytest.raises(ValueError, match="unknown kernel .cubic.*cubic_bspline"):
        sphkit.kernel("cubic", 1)
    for dim in (0, 4, -1):
        with pytest.raises(ValueError, match="dim"):
            sphkit.kernel("bump", dim)
    with pytest.raises(TypeError, match="dim"):
        sphkit.kernel("bump", 1.0)
    with pytest.raises(ValueError, match="truncation"):
        sphkit.kernel("cubic_bspline", 1, truncation=2.0)
    with pytest.raises(ValueError, match="truncation"):
        sphkit.kernel("gaussian", 1, truncation=-2.0)
    with pytest.raises(ValueError, match="normalisation"):
        sphkit.kernel("w_eps", 1, normalisation="printed")
    with pytest.raises(ValueError, match="normalisation"):
        sphkit.kernel("gaussian", 1, normalisation="paper")
    with pytest.raises(TypeError, match="unknown kernel option"):
        sphkit.kernel("gaussian", 1, radius=2.0)


def test_bad_arrays():
    k = kern("quintic_spline", 3)
    with pytest.raises(ValueError, match="dx must have shape"):
        k.gradient(np.ones((4, 2)), 1.0)
    with pytest.raises(ValueError, match="dx"):
        k.gradient(np.array([[np.nan, 0, 0]]), 1.0)
    with pytest.raises(TypeError, match="r must be an array of real numbers"):
        k.w(np.array([1 + 1j]), 1.0)
    with pytest.raises(TypeError, match="r must be an array of real numbers"):
        k.w(["a"], 1.0)
    with pytest.raises(ValueError, match="order"):
        k.derivative(1.0, 1.0, 4)


@pytest.mark.parametrize("h", [1e-310, 1e-200, 1e200])
def test_an_h_whose_values_are_not_representable_is_an_error(h):
    # a subnormal h gave 0.0, a small one inf, a huge one all zeros: never silently
    k = sphkit.kernel("cubic_bspline", 3)
    with pytest.raises(ValueError, match="h = "):
        k.w(np.array([0.0, 0.5]), h)
    with pytest.raises(ValueError, match="h = "):
        k.gradient(np.ones((2, 3)), h)
    assert np.isfinite(k.w(np.array([0.0]), 1e-50)).all()  # small, but representable


@pytest.mark.parametrize("dim", [2, 3])
def test_a_renormalised_gaussian_keeps_unit_mass_at_tiny_truncations(dim):
    from scipy.integrate import quad

    surface = {2: lambda r: 2 * np.pi * r, 3: lambda r: 4 * np.pi * r * r}[dim]
    for t in (1e-3, 1e-6, 1e-9, 1e-12):  # the closed forms lost every digit by 1e-8
        k = sphkit.kernel("gaussian", dim, truncation=t, renormalise=True)
        mass = quad(lambda r, k=k: k.w(np.array([r]), 1.0)[0] * surface(r), 0, t, epsabs=0, epsrel=1e-12)[0]
        assert mass == pytest.approx(1.0, rel=1e-9), t
    with pytest.raises(ValueError, match="truncation"):
        sphkit.kernel("gaussian", 3, truncation=1e-120, renormalise=True)  # its mass underflows


def test_kernel_dimension_is_checked_before_it_reaches_rust():
    with pytest.raises(ValueError, match="dim must be 1, 2 or 3, got -1"):
        sphkit.kernel("gaussian", -1)


def test_an_output_numpy_cannot_allocate_is_a_memory_error_not_a_panic():
    """Under an address-space limit the kernel's output (1.2 GB here) cannot be allocated:
    numpy's MemoryError reaches the caller (it was a PanicException, which `except Exception`
    misses, when the output was made in Rust)."""
    import subprocess
    import sys

    code = (
        "import resource, numpy as np, sphkit\n"
        "r = np.zeros(150_000_000)\n"
        "resource.setrlimit(resource.RLIMIT_AS, (int(2.6e9), resource.RLIM_INFINITY))\n"
        "k = sphkit.kernel('wendland_c4', 1)\n"
        "for f in (k.w, lambda r, h: k.gradient(r, h)):\n"
        "    try:\n"
        "        f(r, 1.0)\n"
        "    except MemoryError:\n"
        "        print('MemoryError')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["MemoryError", "MemoryError"]


def test_a_large_batch_runs_on_every_thread_of_the_pool():
    """1e7 distances are work for the parallel pool: with RAYON_NUM_THREADS=2 two threads of
    the process each spend a real share of the CPU time (read per thread from /proc, so the
    check does not depend on how loaded the machine is)."""
    import os
    import subprocess
    import sys

    if not os.path.isdir("/proc/self/task"):
        pytest.skip("per-thread CPU times need Linux's /proc")
    code = """
import os, numpy as np, sphkit
k = sphkit.kernel("cubic_bspline", 1)
r = np.random.default_rng(0).random(10_000_000) * 2
def ticks():
    out = {}
    for tid in os.listdir("/proc/self/task"):
        with open(f"/proc/self/task/{tid}/stat") as f:
            out[tid] = int(f.read().rsplit(")", 1)[1].split()[11])
    return out
before = ticks()
for derivative in (k.w, k.dw, k.d2w) * 4:
    derivative(r, 1.0)
after = ticks()
print(sorted(after[t] - before.get(t, 0) for t in after))
"""
    env = {**os.environ, "RAYON_NUM_THREADS": "2"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    per_thread = eval(done.stdout.strip())
    total = sum(per_thread)
    assert total > 0, per_thread
    busy = [t for t in per_thread if t >= 0.2 * total]
    assert len(busy) >= 2, f"CPU ticks per thread {per_thread}: the batch ran on one thread"


@pytest.mark.parametrize("call", ["k.d3w(r, 1.0)", "k.gradient(r.reshape(-1, 2), 1.0)"])
def test_ctrl_c_stops_a_long_batch(call):
    """A batch sized to take about two seconds on the parallel pool stops within half a second
    of SIGINT with KeyboardInterrupt (the batch loops check the interrupt between chunks), and
    the process stays usable."""
    script = f"""
        import signal, time, numpy as np, sphkit
        signal.signal(signal.SIGINT, signal.default_int_handler)  # background jobs start with it ignored
        k = sphkit.kernel("bump", 2)
        r = np.random.default_rng(0).random(2_000_000) * 2
        seconds = []
        for _ in range(3):
            t = time.perf_counter()
            {call}
            seconds.append(time.perf_counter() - t)
        n = int(min(2.0 / (min(seconds) / r.size), 1.5e8)) // 2 * 2
        r = np.random.default_rng(1).random(n) * 2
        print("ready", flush=True)
        try:
            {call}
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            print(bool(k.w(np.array([0.5]), 1.0)[0] > 0), flush=True)
        """
    out, elapsed = interrupt_after_ready(script, wait=0.3)
    assert out == ["interrupted", "True"]
    assert elapsed < 0.5, f"took {elapsed:.2f} s to stop"
