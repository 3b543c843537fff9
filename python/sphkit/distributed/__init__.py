"""Boundary value solves over MPI ranks, with PETSc (the ``mpi`` extra; docs/distributed.md).

Run the same script under ``mpiexec -n P``: :func:`sphkit.solve_bvp` picks up
``MPI.COMM_WORLD`` when the process was started by an MPI launcher (or takes ``comm=``), every
rank solves for the particles it owns, and :meth:`DistributedBvpResult.gather` brings the
solution to one rank. Importing :mod:`sphkit` never imports MPI or PETSc: this package does,
when a distributed solve runs.
"""

from .bvp import DistributedBvpResult, solve_bvp, takes

__all__ = ["DistributedBvpResult", "solve_bvp", "takes"]
