"""The distributed time-dependent runs the tests compare with the serial ones, under
``mpiexec -n P``:

    mpiexec -n 2 python tests/distributed_evolve_cases.py [case ...]

Each case runs :func:`sphkit.distributed.evolve` on every rank; rank 0 runs it serially too, at
the distributed run's step, and prints one JSON line per case: the largest difference of the two
histories relative to the largest value, both errors and both steps. ``failures`` runs the
refusals and a blow-up instead (each must raise the same class on every rank); ``--save FILE
CASE`` also writes the case's series.
"""

from __future__ import annotations

import json
import sys

import numpy as np

# the boundary value cases' manufactured solutions (this folder is the script's path)
from distributed_cases import grad_u2, report_failures, u2, u3
from mpi4py import MPI

import sphkit
from sphkit import Method, Problem, geometry
from sphkit.boundary import Condition
from sphkit.distributed import evolve as distributed_evolve

COMM = MPI.COMM_WORLD


def exact2(p, t):
    """u = cos(t) u2: u_t - lap u = (5 cos t - sin t) u2."""
    return np.cos(t) * u2(p)


def problem(name: str) -> Problem:
    """A manufactured heat equation on the named domain, its source and boundary values
    depending on time (exact2 and, in 3D, exp(-t/4) u3 are exact)."""

    def source(p, t):
        return (5 * np.cos(t) - np.sin(t)) * u2(p)

    wall = Condition("dirichlet", exact2)
    if name == "box":
        sides = dict.fromkeys(("left", "right", "bottom", "top"), wall)
        return Problem(2, [(0, 1), (0, 1)], rhs=source, boundary=sides, exact=exact2, initial=u2)
    if name == "disc":
        disc = geometry.Disc([0.0, 0.0], 1.0)
        return Problem(2, disc, rhs=source, boundary={"outer": wall}, exact=exact2, initial=u2)
    if name == "plate_neumann":
        plate = geometry.Box([0, 0], [1, 1]) - geometry.Disc([0.5, 0.5], 0.2).rename(outer="hole")

        def flux(p, t):  # the hole's outward normal points towards its centre
            normal = (np.array([0.5, 0.5]) - p) / 0.2
            return np.cos(t) * np.sum(grad_u2(p) * normal, axis=1)

        sides = {part: wall for part in plate.parts if part != "hole"}
        sides["hole"] = Condition("neumann", flux)
        return Problem(2, plate, rhs=source, boundary=sides, exact=exact2, initial=u2)

    # 3D: lap u3 = 0.25 u3, so u = exp(-t/4) u3 solves u_t = lap u - 0.5 u
    def exact3(p, t):
        return np.exp(-t / 4) * u3(p)

    ball = geometry.Ball([0.0, 0.0, 0.0], 1.0)
    return Problem(
        3, ball, rhs=0.0, c=-0.5, boundary={"outer": Condition("dirichlet", exact3)}, exact=exact3, initial=u3
    )


#: case -> (domain, method, integrator, dt: None for the spectrum's)
RUNS = {
    "box-bdf2": ("box", Method(n=30, degree=3, rtol=1e-13), "bdf2", 0.02),
    "box-rk4": ("box", Method(n=24, degree=3), "rk4", None),
    "disc-backward_euler": ("disc", Method(spacing=0.08, degree=3, rtol=1e-13), "backward_euler", 0.02),
    "plate_neumann-crank_nicolson": (
        "plate_neumann",
        Method(spacing=0.04, degree=3, rtol=1e-13),
        "crank_nicolson",
        0.02,
    ),
    "plate_neumann-ssp_rk3": ("plate_neumann", Method(spacing=0.05, degree=3, rtol=1e-13), "ssp_rk3", None),
    "ball-forward_euler": ("ball", Method(spacing=0.25, degree=3), "forward_euler", None),
}
T_END = 0.1


def compare(case: str) -> None:
    name, m, integrator, dt = RUNS[case]
    prob = problem(name)
    outputs = [T_END / 2, T_END]
    run = distributed_evolve(prob, m, T_END, dt=dt, integrator=integrator, outputs=outputs, comm=COMM)
    whole = run.gather()
    if len(sys.argv) > 2 and sys.argv[1] == "--save":
        run.save(sys.argv[2])
    if COMM.Get_rank() == 0:
        assert whole is not None
        serial = sphkit.evolve(prob, m, T_END, dt=run.dt, integrator=integrator, outputs=outputs, comm=False)
        # the serial spectrum's step, from its own eigenvalues, for the explicit runs' default
        own = sphkit.evolve(prob, m, T_END, integrator=integrator, comm=False) if dt is None else serial
        scale = np.max(np.abs(serial.history))
        line = {
            "case": case,
            "ranks": COMM.Get_size(),
            "particles": len(whole.points),
            "same_points": bool(np.array_equal(whole.points, serial.points)),
            "same_times": bool(np.array_equal(whole.t, serial.t)),
            "difference": float(np.max(np.abs(whole.history - serial.history)) / scale),
            "error": whole.errors["max"],
            "serial_error": serial.errors["max"],
            "dt": run.dt,
            "serial_dt": own.dt,
            "radius": None if run.spectrum is None else run.spectrum.radius,
            "serial_radius": None if own.spectrum is None else own.spectrum.radius,
            "owned": COMM.gather(len(run.points), root=0),
        }
        print(json.dumps(line), flush=True)
    else:
        COMM.gather(len(run.points), root=0)


def estimates() -> None:
    """The error estimate of a run over the ranks against the serial one, implicit and
    explicit, on the box: rank 0 prints one JSON line each."""
    prob = problem("box")
    for integrator, dt in (("bdf2", 0.02), ("rk4", None)):
        m = Method(n=16, degree=3, rtol=1e-13)
        run = distributed_evolve(prob, m, T_END, dt=dt, integrator=integrator, estimate=True, comm=COMM)
        if COMM.Get_rank() == 0:
            serial = sphkit.evolve(prob, m, T_END, dt=run.dt, integrator=integrator, estimate=True, comm=False)
            details = next(r.details for r in run.built if r.stage == "estimate")
            serial_details = next(r.details for r in serial.built if r.stage == "estimate")
            line = {
                "integrator": integrator,
                "ranks": COMM.Get_size(),
                "errors": run.errors,
                "serial_errors": serial.errors,
                "dt": details["dt"],
                "serial_dt": serial_details["dt"],
            }
            print(json.dumps(line), flush=True)


def failures() -> None:
    """Refusals and a blow-up raise the same class on every rank, and no rank hangs; rank 0
    prints what each rank raised."""
    prob = problem("box")
    m = Method(n=16, degree=3)

    def failing(p, t):  # fails part way, on the ranks that own particles near x = 1 alone
        if t > 0.03 and np.any(p[:, 0] > 0.9):
            raise ValueError("the source cannot be evaluated here")
        return 0 * p[:, 0]

    partial = Problem(2, [(0, 1), (0, 1)], rhs=failing, boundary=prob.boundary, initial=u2)
    attempts = {
        "estimate": lambda: sphkit.evolve(prob, m, T_END, estimate="sometimes", comm=COMM),
        "options": lambda: distributed_evolve(prob, m, T_END, comm=COMM, options=["ksp_type"]),
        "above_limit": lambda: distributed_evolve(prob, m, T_END, dt=0.05, integrator="rk4", comm=COMM),
        "blow_up": lambda: distributed_evolve(prob, m, 5.0, dt=0.05, integrator="rk4", check=False, comm=COMM),
        "one_rank_fails": lambda: distributed_evolve(partial, m, T_END, dt=0.01, comm=COMM),
        "ghost": lambda: distributed_evolve(prob, Method(n=16, boundary="ghost"), T_END, comm=COMM),
    }
    report_failures(attempts)


if __name__ == "__main__":
    asked = sys.argv[1:] or ["all"]
    if asked[0] == "--save":
        asked = asked[2:]
    if asked == ["failures"]:
        failures()
    elif asked == ["estimates"]:
        estimates()
    else:
        for case in RUNS:
            if "all" in asked or case in asked:
                compare(case)
