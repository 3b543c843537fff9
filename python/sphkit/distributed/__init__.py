"""Boundary value solves and time-dependent runs over MPI ranks, with PETSc (the ``mpi``
extra; docs/distributed.md).

Run the same script under ``mpiexec -n P``: :func:`sphkit.solve_bvp` and :func:`sphkit.evolve`
pick up ``MPI.COMM_WORLD`` when the process was started by an MPI launcher (or take ``comm=``),
every rank solves for the particles it owns, and ``gather()`` on the result brings the
solution to one rank. Importing :mod:`sphkit` never imports MPI or PETSc: this package does,
when a distributed solve runs.
"""

from .bvp import DistributedBvpResult, solve_bvp, takes
from .evolution import DistributedEvolveResult, evolve

__all__ = ["DistributedBvpResult", "DistributedEvolveResult", "evolve", "solve_bvp", "takes"]
