"""The distributed solves the tests compare with the serial ones, run under ``mpiexec -n P``:

    mpiexec -n 2 python tests/distributed_cases.py [case ...]

Each case solves on every rank with :func:`sphkit.distributed.solve_bvp`; rank 0 solves it
serially too and prints one JSON line per case: the largest difference of the two solutions
relative to the largest value, both errors and the iterations. ``failures`` runs the refusals
instead (each must raise the same class on every rank); ``timing`` one large case.
"""

from __future__ import annotations

import json
import sys

import numpy as np
from mpi4py import MPI

import sphkit
from sphkit import Method, Problem, geometry
from sphkit.boundary import Condition
from sphkit.distributed import solve_bvp as distributed_solve
from sphkit.particles import ParticleSet

COMM = MPI.COMM_WORLD


def u2(p):
    return np.sin(2 * p[:, 0]) * np.cos(p[:, 1])


def grad_u2(p):
    return np.stack([2 * np.cos(2 * p[:, 0]) * np.cos(p[:, 1]), -np.sin(2 * p[:, 0]) * np.sin(p[:, 1])], axis=1)


def u3(p):
    return np.sin(p[:, 0]) * np.cos(p[:, 1]) * np.exp(p[:, 2] / 2)


def problem(name: str) -> Problem:
    """A manufactured Poisson problem on the named domain (u2 and u3 are exact)."""
    if name == "box":
        sides = {s: Condition("dirichlet", u2) for s in ("left", "right", "bottom", "top")}
        return Problem(2, [(0, 1), (0, 1)], rhs=lambda p: -5 * u2(p), boundary=sides, exact=u2)
    if name == "disc":
        disc = geometry.Disc([0.0, 0.0], 1.0)
        return Problem(2, disc, rhs=lambda p: -5 * u2(p), boundary={"outer": Condition("dirichlet", u2)}, exact=u2)
    plate = geometry.Box([0, 0], [1, 1]) - geometry.Disc([0.5, 0.5], 0.2).rename(outer="hole")
    if name == "plate":
        sides = {part: Condition("dirichlet", u2) for part in plate.parts}
        return Problem(2, plate, rhs=lambda p: -5 * u2(p), boundary=sides, exact=u2)
    if name == "plate_neumann":
        # the hole's outward normal points into the hole, towards its centre
        def flux(p):
            normal = (np.array([0.5, 0.5]) - p) / 0.2
            return np.sum(grad_u2(p) * normal, axis=1)

        sides = {part: Condition("dirichlet", u2) for part in plate.parts if part != "hole"}
        sides["hole"] = Condition("neumann", flux)
        return Problem(2, plate, rhs=lambda p: -5 * u2(p), boundary=sides, exact=u2)
    ball = geometry.Ball([0.0, 0.0, 0.0], 1.0)
    return Problem(3, ball, rhs=lambda p: -1.25 * u3(p), boundary={"outer": Condition("dirichlet", u3)}, exact=u3)


def method(name: str, degree: int) -> Method:
    """A small method for the case; rtol well below the 1e-9 the comparison asks for. A name
    ending in ``_lattice`` fills its region from a lattice, which every rank places its part of."""
    if name.endswith("_lattice"):
        base = method(name.removesuffix("_lattice"), degree)
        return Method(spacing=base.spacing, degree=degree, rtol=base.rtol, layout="lattice")
    if name == "box":
        # degree 7 at the wide h whose multigrid is built from the low-order surrogate
        return Method(n=40, degree=degree, rtol=1e-13, hdx=3.5 if degree == 7 else None)
    # the disc at 0.03 has weak rows its operators stage refits wider (the halo must hold them)
    spacing = {"disc": 0.03, "plate": 0.03, "plate_neumann": 0.03, "ball": 0.15}[name]
    return Method(spacing=spacing, degree=degree, rtol=1e-13)


def compare(name: str, degree: int) -> None:
    prob, m = problem(name.removesuffix("_lattice")), method(name, degree)
    result = distributed_solve(prob, m, comm=COMM)
    whole = result.gather()
    if len(sys.argv) > 2 and sys.argv[1] == "--save":
        result.save(sys.argv[2])
    if COMM.Get_rank() == 0:
        serial = sphkit.solve_bvp(prob, m, estimate=False, comm=False)
        same_points = bool(np.array_equal(whole.points, serial.points))
        difference = float(np.max(np.abs(whole.u - serial.u)) / np.max(np.abs(serial.u)))
        line = {
            "case": f"{name}-d{degree}",
            "ranks": COMM.Get_size(),
            "unknowns": whole.n_unknowns,
            "same_points": same_points,
            "difference": difference,
            "error": whole.errors["max"],
            "serial_error": serial.errors["max"],
            "serial_condition": serial.condition,
            "iterations": whole.iterations,
            "surrogate": next(r.details["surrogate"] for r in whole.built if r.stage == "solve") is not None,
            "placed_by_ranks": any("each placed by its rank" in r.text for r in whole.built),
        }
        print(json.dumps(line), flush=True)


def estimates() -> None:
    """The error estimate over the ranks against the serial one, on three cases: rank 0
    prints one JSON line each."""
    # degree 5 adds the convergence check (degree 3) and a degree-7 reference
    for name, degree in (("box", 5), ("plate_neumann", 3), ("disc_lattice", 3)):
        prob, m = problem(name.removesuffix("_lattice")), method(name, degree)
        whole = distributed_solve(prob, m, comm=COMM, estimate=True).gather()
        if COMM.Get_rank() == 0:
            serial = sphkit.solve_bvp(prob, m, estimate=True, comm=False)
            line = {
                "case": f"{name}-d{degree}",
                "ranks": COMM.Get_size(),
                "errors": whole.errors,
                "serial_errors": serial.errors,
                "warnings": len(whole.warnings),
                "serial_warnings": len(serial.warnings),
                "record": next(r.details for r in whole.built if r.stage == "estimate"),
                "serial_record": next(r.details for r in serial.built if r.stage == "estimate"),
            }
            print(json.dumps(line), flush=True)


def failures() -> None:
    """Bad input raises the same class on every rank, and no rank hangs; rank 0 prints what
    each rank raised."""
    prob = problem("box")
    line = Problem(
        1, [(0, 1)], rhs=1.0, boundary={"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 0.0)}
    )
    two = ParticleSet(np.array([[0.0], [1.0]]), np.array([0.5, 0.5]), 1.0, on_wall=np.array([[1, 0], [0, 1]], bool))
    attempts = {
        "ghost": lambda: distributed_solve(prob, Method(n=20, boundary="ghost"), comm=COMM),
        "serial_solver": lambda: distributed_solve(prob, Method(n=20, solver="band_lu"), comm=COMM),
        "empty_rank": lambda: distributed_solve(line, Method(), particles=two, comm=COMM),
        "not_converging": lambda: distributed_solve(
            prob, Method(n=40, solver="gmres"), comm=COMM, options={"ksp_max_it": 2}
        ),
        # two discs far apart: the middle third of the lattice lies outside both
        "empty_region_rank": lambda: distributed_solve(
            Problem(
                2,
                geometry.Disc([0.0, 0.0], 0.3) | geometry.Disc([3.0, 0.0], 0.3).rename(outer="right"),
                rhs=1.0,
                boundary={"outer": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 0.0)},
            ),
            Method(spacing=0.05, layout="lattice"),
            comm=COMM,
        ),
        # rank 1 asks for another degree
        "disagreeing": lambda: distributed_solve(
            prob, Method(n=30, degree=5 if COMM.Get_rank() == 1 else 3), comm=COMM
        ),
    }
    report_failures(attempts)


def report_failures(attempts: dict) -> None:
    """Run each attempt on every rank; rank 0 prints what each rank raised, as one JSON line."""
    outcomes = {}
    for label, attempt in attempts.items():
        try:
            attempt()
            outcomes[label] = "no error"
        except Exception as exc:  # the test checks the class and the message
            outcomes[label] = f"{type(exc).__name__}: {exc}"
    every = COMM.gather(outcomes, root=0)
    if COMM.Get_rank() == 0:
        print(json.dumps({"failures": every}), flush=True)


CASES = [(name, degree) for name in ("box", "disc", "plate", "plate_neumann", "ball") for degree in (3, 5)]
CASES += [("box", 7), *((f"{name}_lattice", 3) for name in ("disc", "plate_neumann", "ball"))]

if __name__ == "__main__":
    asked = sys.argv[1:] or ["all"]
    if asked[0] == "--save":  # --save FILE CASE: the case, written as a parallel dataset
        asked = asked[2:]
    if asked == ["failures"]:
        failures()
    elif asked == ["estimates"]:
        estimates()
    else:
        for name, degree in CASES:
            if "all" in asked or f"{name}-d{degree}" in asked:
                compare(name, degree)
