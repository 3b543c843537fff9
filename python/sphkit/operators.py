"""SPH particle operators assembled in Rust, returned as ``scipy.sparse.csr_array``.

Every function takes particle positions (shape (N,) in 1D or (N, d)), volumes V = m/rho
(shape (N,), or one number for all), a kernel from :func:`sphkit.kernel` and the smoothing length
``h`` (a length, in the units of the positions; for the corrected form also one per particle,
where the spacing varies: row i then weighs its neighbours by W(x_j - x_i, h_i)), and returns
matrices acting on nodal values:
row ``i`` gives the operator at particle ``i``. Neighbours are all particles within
``kernel.support * h``; pass ``neighbours=`` (a :class:`sphkit.Neighbours` of the same points,
found within at least that radius) to reuse a search. ``periodic=`` (a box length, or one per
axis, None or inf for an open axis, as :func:`sphkit.neighbours` takes it) assembles on a
periodic box: coordinates are wrapped into it and displacements are minimum images, which
needs the kernel's reach at most half the box.

Laplacian forms (:data:`LAPLACIAN_FORMS`):

- ``"direct"``: sum_j V_j f_j lap W_ij, the paper's operator (W'' in 1D). Its rows do not sum to
  zero near boundaries, nor anywhere for kernels with an edge jump (w_eps): it is not consistent.
- ``"brookshaw"``: 2 sum_j V_j (f_i - f_j) (x_ij . grad W_ij) / (r_ij^2 + eta^2), eta = 0.1 h.
  Rows sum to zero; first-order accurate at best near boundaries and on irregular particles.
- ``"corrected"``: weights exact for every polynomial of degree <= ``degree`` (default 3) on any
  layout, boundary rows included: order ``degree - 1`` (2, 4, 6 for degree 3, 5, 7).

Gradient forms (:data:`GRADIENT_FORMS`): ``"plain"`` and ``"corrected"`` (Bonet & Lok 1999).
"""

from __future__ import annotations

import numbers

import numpy as np
import scipy.sparse as sp

from . import _native
from ._validate import choice, particles, periodic_box, point_array, positive_scalar, real_array
from .errors import InsufficientNeighboursError
from .kernels import Kernel
from .neighbour_search import Neighbours

LAPLACIAN_FORMS: tuple[str, ...] = ("direct", "brookshaw", "corrected")
GRADIENT_FORMS: tuple[str, ...] = ("plain", "corrected")
#: a per-particle h is searched in bands of h this factor wide (rows of a band share a search)
VARYING_BAND = 1.5
#: the polynomial degrees the corrected operators reproduce (a Laplacian needs at least 2)
DEGREES = range(1, int(_native.MAX_DEGREE) + 1)


def reach_dx_for_degree(degree: int) -> float:
    """The kernel reach (support radius, in particle spacings) the paper sweep gives the
    corrected Laplacian of `degree`: max(2.6, 1.25 (degree + 1)), 5, 7.5 and 10 for degrees 3, 5
    and 7; fixed before any error was seen, and used wherever sphkit chooses h itself (the
    error estimate's reference solves, ``tolerance``)."""
    return max(2.6, 1.25 * (degree + 1))


def form_label(form: str, degree: int | None = None) -> str:
    """The Laplacian's name in reports and scenes: the form, or ``corrected<degree>`` for the
    corrected form of a given degree (``"corrected"`` alone means the default degree, 3)."""
    return f"corrected{degree}" if form == "corrected" and degree is not None else form


def parse_form_label(label: str) -> tuple[str, int | None]:
    """The form and degree a :func:`form_label` names (degree None when the label gives none)."""
    if label in LAPLACIAN_FORMS:
        return label, None
    digits = label.removeprefix("corrected")
    if label.startswith("corrected") and digits.isdigit():
        return "corrected", int(digits)
    raise ValueError(f"unknown Laplacian {label!r}; choose one of {list(LAPLACIAN_FORMS)} or corrected<degree>")


def check_degree(degree, order: int = 2, name: str = "degree") -> int:
    """`degree` as an int in ``order..max(DEGREES)``: a functional with derivatives of order
    `order` needs at least that degree (the Laplacian 2, a gradient 1)."""
    if isinstance(degree, bool) or not isinstance(degree, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(degree).__name__}")
    degree = int(degree)
    if not order <= degree <= DEGREES[-1]:
        raise ValueError(f"{name} must be in {order}..{DEGREES[-1]} (derivatives of order {order}), got {degree}")
    return int(degree)


def _check_kernel(kernel, dim: int) -> Kernel:
    if not isinstance(kernel, Kernel):
        raise TypeError(f"kernel must be a sphkit.Kernel (from sphkit.kernel), got {type(kernel).__name__}")
    if kernel.dim != dim:
        raise ValueError(f"kernel is {kernel.dim}D but the points are {dim}D")
    return kernel


def csr(indptr, indices, data, shape) -> sp.csr_array:
    """A ``csr_array`` on the arrays (no copy): what crosses from Rust is (indptr, indices, data)."""
    return sp.csr_array((data, indices, indptr), shape=shape)


class Assembly:
    """The inputs of one assembly, checked once: target and source particles (volumes on the
    sources), the kernel, h, and the neighbour pattern the operators built from it share.

    Sources default to the targets; ghosts are appended as extra sources (the targets must then
    be the first sources for the forms that put weight on the diagonal). The pattern comes from
    ``neighbours`` when given, or from :meth:`find_neighbours` (for several operators on one
    search: it stays in Rust, and the matrices assembled on all its rows share its index arrays,
    read-only), or ``pattern`` (``(indptr, indices)`` int64 arrays a caller found: every
    source within each target's reach, sorted in each row); otherwise each assembly finds its
    neighbours itself, in the same Rust call.
    """

    def __init__(
        self,
        points,
        volumes,
        kernel,
        h,
        *,
        sources=None,
        source_volumes=None,
        neighbours=None,
        pattern=None,
        periodic=None,
    ):
        dim = point_array(points, "points").shape[1]
        self.periodic = periodic_box(periodic, dim)
        if sources is None:
            self.targets = self.sources = particles(points, volumes, periodic=self.periodic)
        else:
            self.targets = particles(points, periodic=self.periodic)
            self.sources = particles(sources, source_volumes, name="sources", periodic=self.periodic)
        self.dim = self.targets.dim
        if self.sources.dim != self.dim:
            raise ValueError(f"sources are {self.sources.dim}D but the points are {self.dim}D")
        self.kernel = _check_kernel(kernel, self.dim)
        #: h per target where it varies (None: one h for all), and the largest h
        self.target_h = None
        if np.ndim(h) == 0:
            self.h = positive_scalar(h, "h")
        else:
            hs = real_array(h, "h")
            if hs.shape != (len(self.targets),):
                raise ValueError(f"h must be one length or one per target ({len(self.targets)},), got shape {hs.shape}")
            if not np.all(np.isfinite(hs) & (hs > 0)):
                raise ValueError("h must be finite and > 0 at every target")
            self.target_h, self.h = hs, float(hs.max())
        self.shape = (len(self.targets), len(self.sources))
        self.pattern = pattern if neighbours is None else self._given(neighbours)
        if self.periodic is not None:
            self.find_neighbours()  # the periodic search: the assemblies' own one is open

    def __getstate__(self) -> dict:
        # a pattern kept in Rust travels as its (indptr, indices) arrays
        state = dict(self.__dict__)
        if isinstance(self.pattern, _native.Pattern):
            state["pattern"] = (np.array(self.pattern.indptr), np.array(self.pattern.indices))
        return state

    def _given(self, nb) -> tuple[np.ndarray, np.ndarray]:
        if not isinstance(nb, Neighbours):
            raise TypeError(f"neighbours must be a sphkit.Neighbours (from sphkit.neighbours), got {type(nb).__name__}")
        if nb.shape != self.shape:
            raise ValueError(
                f"neighbours are lists of {nb.shape[0]} rows x {nb.shape[1]} points, the operator {self.shape}"
            )
        reach = self.kernel.support * self.h
        if nb.periodic != self.periodic:
            raise ValueError(
                f"neighbours were found with periodic={nb.periodic}, the operator has periodic={self.periodic}"
            )
        if nb.radius < reach:
            raise ValueError(
                f"neighbours were found within {nb.radius:g}, less than the kernel's reach {reach:g} "
                f"(kernel.support * h): search again with radius >= {reach:g}"
            )
        return nb.indptr, nb.indices

    @property
    def radius(self) -> float:
        """The kernel's reach, ``kernel.support * h``."""
        return self.kernel.support * self.h

    def pairwise(self, form: str, eta: float = 0.1) -> list[sp.csr_array]:
        """The kernel-sum operators of `form` (one matrix, or one per axis for the gradients)."""
        if self.target_h is not None:
            raise ValueError(f"the {form} form needs one h for all particles; a per-particle h needs form 'corrected'")
        native = _native.Assembly(self.targets, self.sources, self.kernel._native, self.h, pattern=self.pattern)
        indptr, indices, data = native.pairwise(form, eta)
        mats = [csr(indptr, indices, data[0], self.shape)]
        mats += [csr(indptr.copy(), indices.copy(), d, self.shape) for d in data[1:]]
        return mats

    def reproducing(self, *, second=(0, 0, 0), first=(0, 0, 0), value=0.0, degree=3, rows=None, directions=None):
        """The polynomial-reproducing functional sum_a second[a] u_aa + sum_a first[a] u_a +
        value u at every target, or at the targets ``rows`` only (row k of the result is target
        ``rows[k]``); with ``directions`` (one vector per row) the derivative along each."""
        if rows is not None:
            rows = np.ascontiguousarray(rows, dtype=np.int64)
        if directions is not None:
            if any(float(v) != 0 for v in (*second, *first, value)):
                raise ValueError("directions: replace second, first and value: give one or the other")
            functional = np.ascontiguousarray(directions, dtype=np.float64)
        else:
            functional = ([float(v) for v in second], [float(v) for v in first], float(value))
        h = self.h if self.target_h is None else self.target_h
        pattern = None
        if self.pattern is not None or rows is not None or self.target_h is not None:
            self.find_neighbours()
            pattern = self.pattern
        try:
            native = _native.Assembly(self.targets, self.sources, self.kernel._native, h, pattern=pattern)
            indptr, indices, data = native.reproducing(int(degree), functional, rows)
        except InsufficientNeighboursError as exc:
            span = self._span()
            if span < self.dim:
                where = {0: "at one point", 1: "on one line", 2: "in one plane"}[span]
                raise InsufficientNeighboursError(
                    f"the particles all lie {where} ({span}-dimensional) in {self.dim}D: no h gives them a degree-{degree} "
                    f"fit in {self.dim}D; give the points as {max(span, 1)}D coordinates",
                    exc.particle,
                ) from None
            raise
        nrows = self.shape[0] if rows is None else len(rows)
        return csr(indptr, indices, data, (nrows, self.shape[1]))

    def _span(self) -> int:
        """The dimension of the affine hull of the sources (0 for one point, 1 for a line...)."""
        pts = self.sources.points.reshape(len(self.sources), self.dim)
        centred = pts - pts.mean(axis=0)
        scale = float(np.abs(centred).max()) if len(pts) > 1 else 0.0
        if not (scale > 0 and np.isfinite(scale)):
            return 0 if scale == 0 else self.dim
        centred = centred / scale  # coordinates near the float range would overflow the squares
        s = np.linalg.svd(centred.T @ centred, compute_uv=False)
        return int(np.sum(s > 1e-20 * max(float(s.max()), 1e-300)))

    def find_neighbours(self) -> None:
        """Find the neighbour pattern now, once for every operator assembled after."""
        if self.pattern is None and self.target_h is not None:
            self.pattern = self._varying_pattern()
        if self.pattern is None:
            search = _native.NeighbourSearch(self.sources, self.radius, periodic=self.periodic)
            self.pattern = search.pattern() if self.targets is self.sources else search.query_pattern(self.targets)

    def _varying_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """Each target's sources within kernel.support * h_i: one search per band of h (a factor
        VARYING_BAND wide), its lists cut to each row's own reach."""
        reach = self.kernel.support * self.target_h
        band = np.floor(np.log(reach / reach.min()) / np.log(VARYING_BAND)).astype(np.int64)
        points = self.targets.points.reshape(len(self.targets), self.dim)
        counts = np.zeros(len(points), dtype=np.int64)
        lists: list[tuple[np.ndarray, np.ndarray]] = []
        for b in np.unique(band):
            rows = np.flatnonzero(band == b)
            search = _native.NeighbourSearch(self.sources, float(reach[rows].max()), periodic=self.periodic)
            indptr, indices, distances = search.query(particles(points[rows], periodic=self.periodic))
            row = np.repeat(rows, np.diff(indptr))
            keep = distances <= reach[row]
            np.add.at(counts, row[keep], 1)
            lists.append((row[keep], indices[keep]))
        row = np.concatenate([r for r, _ in lists])
        col = np.concatenate([c for _, c in lists])
        order = np.lexsort((col, row))
        return np.concatenate([[0], np.cumsum(counts)]).astype(np.int64), col[order].astype(np.int64)

    @property
    def pairs(self) -> int:
        """Neighbour pairs in the pattern (0 before it is found)."""
        if self.pattern is None:
            return 0
        return self.pattern.nnz if isinstance(self.pattern, _native.Pattern) else len(self.pattern[1])

    def neighbour_counts(self) -> np.ndarray:
        """The neighbours of each target (int64; the pattern is found first if it is not yet)."""
        self.find_neighbours()
        indptr = self.pattern.indptr if isinstance(self.pattern, _native.Pattern) else self.pattern[0]
        return np.diff(indptr)


def reproducing_fit(points, sources, source_volumes, kernel, h, pattern, degree: int, *, periodic=None) -> sp.csr_array:
    """The degree-`degree` least-squares fit's values at `points` from the `sources` of a given
    `pattern` (``(indptr, indices)``, one row per point), weighted by `kernel` at `h` (one length
    or one per point): row i reproduces every polynomial of the degree at ``points[i]``."""
    asm = Assembly(
        points, None, kernel, h, sources=sources, source_volumes=source_volumes, pattern=pattern, periodic=periodic
    )
    return asm.reproducing(value=1.0, degree=degree)


def widen_until_fit(fit, h, wider, *, widen: float, widenings: int):
    """``fit(h)``, retried while it raises an :class:`InsufficientNeighboursError` naming a
    particle: each retry multiplies `h` (one length or one per row) by `widen` where
    ``wider(error, h)`` is true, at most `widenings` attempts in all. None when the last
    attempt fails too, or when `wider` leaves the named particle as it was (the caller's error
    says what to change)."""
    for _ in range(widenings):
        try:
            return fit(h)
        except InsufficientNeighboursError as exc:
            if exc.particle is None:
                raise
            grow = wider(exc, h)
            if not grow[exc.particle]:
                return None
            h = np.where(grow, widen, 1.0) * h
    return None


def interpolation(points, volumes, kernel, h, *, shepard: bool = False, neighbours=None, periodic=None) -> sp.csr_array:
    """The SPH interpolant: (A f)_i = sum_j V_j f_j W(x_i - x_j, h); rows normalised if ``shepard``."""
    asm = Assembly(points, volumes, kernel, h, neighbours=neighbours, periodic=periodic)
    return asm.pairwise("shepard" if shepard else "interpolation")[0]


def gradient(points, volumes, kernel, h, *, form: str = "plain", neighbours=None, periodic=None) -> list[sp.csr_array]:
    """One matrix per axis. ``"plain"``: sum_j V_j f_j grad W_ij; ``"corrected"``: Bonet & Lok
    (1999), sum_j V_j (f_j - f_i) M_i^-1 grad W_ij, exact for linear fields."""
    choice(form, "form", GRADIENT_FORMS)
    asm = Assembly(points, volumes, kernel, h, neighbours=neighbours, periodic=periodic)
    return asm.pairwise("gradient" if form == "plain" else "corrected_gradient")


def laplacian(
    points, volumes, kernel, h, *, form="corrected", degree=3, eta=0.1, neighbours=None, periodic=None
) -> sp.csr_array:
    """The Laplacian in one of :data:`LAPLACIAN_FORMS` (see the module docs); ``degree`` for
    the corrected form, ``eta`` (in units of h) for Brookshaw's."""
    return linear_operator(
        points, volumes, kernel, h, a=1.0, form=form, degree=degree, eta=eta, neighbours=neighbours, periodic=periodic
    )


def linear_operator(
    points,
    volumes,
    kernel,
    h,
    *,
    a=1.0,
    b=0.0,
    c=0.0,
    form="corrected",
    degree=3,
    eta=0.1,
    neighbours=None,
    periodic=None,
) -> sp.csr_array:
    """a u'' + b u' + c u in 1D, a lap u + b . grad u + c u in 2D/3D (b a scalar or per-axis).

    Only the terms with non-zero coefficients are assembled. With ``form="corrected"`` the whole
    operator is one polynomial-reproducing functional; otherwise the Laplacian of ``form`` plus
    the plain gradient and the identity.
    """
    asm = Assembly(points, volumes, kernel, h, neighbours=neighbours, periodic=periodic)
    return equation_operator(asm, Coefficients.of(a, b, c, asm.dim), form, degree, eta)[0]


class Coefficients:
    """The coefficients of a lap u + b . grad u + c u, checked: a, c finite real numbers and
    b one finite number per axis (a scalar is the same on every axis)."""

    __slots__ = ("a", "b", "c")

    def __init__(self, a: float, b: np.ndarray, c: float):
        self.a, self.b, self.c = a, b, c

    @classmethod
    def of(cls, a, b, c, dim: int) -> Coefficients:
        def number(v, name):
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                raise TypeError(f"{name} must be a real number, got {type(v).__name__} {v!r}")
            if not np.isfinite(float(v)):
                raise ValueError(f"{name} must be finite, got {v!r}")
            return float(v)

        bvec = real_array(b, "b") if not isinstance(b, numbers.Real) else np.full(dim, float(b))
        if bvec.shape not in ((), (dim,)) or not np.all(np.isfinite(bvec)):
            raise ValueError(f"b must be finite, one number or one per axis ({dim}), got {b!r}")
        return cls(number(a, "a"), np.broadcast_to(bvec, (dim,)).astype(float), number(c, "c"))

    def terms(self) -> list[str]:
        """The terms with non-zero coefficients: "lap", "grad", "identity"."""
        return [t for t, on in (("lap", self.a != 0), ("grad", np.any(self.b != 0)), ("identity", self.c != 0)) if on]


def diagonal_shares(M: sp.csr_array, columns: np.ndarray) -> np.ndarray:
    """``|M[k, columns[k]]| / sum_j |M[k, j]|`` for each row k: how much of its row's l1 norm
    each row's diagonal (the entry at its own particle's column) holds; 0 for an empty row."""
    M = sp.csr_array(M)
    return _native.diagonal_shares(M.shape[1], _arrays(M), np.ascontiguousarray(columns, dtype=np.int64))


def replaced_rows(M: sp.csr_array, rows: np.ndarray, R: sp.csr_array) -> sp.csr_array:
    """`M` with row ``rows[k]`` replaced by row k of `R` (the same columns), in one pass."""
    M, R = sp.csr_array(M), sp.csr_array(R)
    if R.shape != (len(rows), M.shape[1]):
        raise ValueError(
            f"R must have one row per listed row and M's columns: ({len(rows)}, {M.shape[1]}), got {R.shape}"
        )
    listed = np.ascontiguousarray(rows, dtype=np.int64)
    indptr, indices, data = _native.stack_rows(M.shape[0], M.shape[1], [(listed, _arrays(R))], base=_arrays(M))
    return csr(indptr, indices, data, M.shape)


def _arrays(M: sp.csr_array) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A CSR matrix's arrays as the bindings take them: int64 indptr and indices, float64 data."""
    return (
        np.ascontiguousarray(M.indptr, dtype=np.int64),
        np.ascontiguousarray(M.indices, dtype=np.int64),
        np.ascontiguousarray(M.data, dtype=np.float64),
    )


def equation_operator(asm: Assembly, coef: Coefficients, form: str, degree: int, eta: float, rows=None):
    """a lap u + b . grad u + c u on `asm`, assembling only the non-zero terms, at every target
    or at `rows`; returns the matrix and what was built: the terms and the kernel derivative
    orders the assembly evaluated."""
    choice(form, "form", LAPLACIAN_FORMS)
    terms = coef.terms()
    if not terms:
        raise ValueError("a, b and c are all zero: the operator would be zero")
    if form == "corrected":
        order = 2 if coef.a != 0 else (1 if "grad" in terms else 0)
        degree = check_degree(degree, order)
        first = np.zeros(3)
        first[: asm.dim] = coef.b
        M = asm.reproducing(second=(coef.a,) * 3, first=first, value=coef.c, degree=degree, rows=rows)
        return M, {
            "form": form,
            "degree": degree,
            "terms": terms,
            "kernel_orders": _native.kernel_orders("reproducing", asm.dim),
        }
    eta = positive_scalar(eta, "eta")
    if len(terms) > 1:
        asm.find_neighbours()  # one search for every term
    orders: set[int] = set()
    out = None
    combined = False  # a native matrix is checked finite; arithmetic on it here may overflow
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused below, by name
        if coef.a != 0:
            out = asm.pairwise(form, eta=eta)[0]
            if coef.a != 1:
                out.data *= coef.a
                combined = True
            orders |= set(_native.kernel_orders(form, asm.dim))
        if "grad" in terms:
            for axis, g in enumerate(asm.pairwise("gradient")):
                if coef.b[axis] != 0:
                    out = coef.b[axis] * g if out is None else out + coef.b[axis] * g
                    combined = True
            orders |= set(_native.kernel_orders("gradient", asm.dim))
        if coef.c != 0:
            eye = coef.c * sp.eye_array(*asm.shape, format="csr")
            out = eye if out is None else out + eye
            combined = True
    assert out is not None  # some term is non-zero (checked above)
    if combined and not np.all(np.isfinite(out.data)):
        raise ValueError(
            "the operator overflows float64: its coefficients (a, b, c) times the kernel sums (volumes / h^d, "
            "h^-2) pass 1.8e308; scale the problem to moderate values"
        )
    out = sp.csr_array(out)
    if rows is not None:
        out = out[np.asarray(rows, dtype=np.int64)]
    return out, {
        "form": form,
        "terms": terms,
        "kernel_orders": sorted(orders),
        **({"eta": eta} if form == "brookshaw" else {}),
    }
