"""The MPI communicator a distributed solve runs on, and failures that reach every rank.

mpi4py and petsc4py are imported here and only here, when a distributed solve asks for them:
the serial package never imports MPI or PETSc.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

from .. import errors

T = TypeVar("T")

#: environment variables an MPI launcher sets in every process it starts (Open MPI, MPICH and
#: Intel MPI's Hydra, PMIx): a process that has one was started under ``mpiexec``
LAUNCHER_VARIABLES: tuple[str, ...] = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "MPI_LOCALNRANKS")

#: what to install for the distributed path
INSTALL_HINT = (
    "the distributed path needs the 'mpi' extra: the OS packages libpetsc-real3.18-dev (PETSc with Open MPI) and "
    'then, with PETSC_DIR set to the PETSc they install, pip install --no-build-isolation "sphkit[mpi]" '
    "(docs/distributed.md has the recipe)"
)


def launcher_variable() -> str | None:
    """The first of :data:`LAUNCHER_VARIABLES` set in this process, if any."""
    return next((name for name in LAUNCHER_VARIABLES if name in os.environ), None)


def mpi() -> Any:
    """mpi4py's ``MPI`` module (initialising MPI), or ImportError saying what to install."""
    try:
        from mpi4py import MPI
    except ImportError as exc:
        raise ImportError(f"mpi4py is not installed ({exc}); {INSTALL_HINT}") from None
    return MPI


def petsc() -> Any:
    """petsc4py's ``PETSc`` module (initialised with this process's command line, so ``-ksp_*``
    and ``-pc_*`` options reach the solver), or ImportError saying what to install."""
    try:
        import sys

        import petsc4py

        petsc4py.init(sys.argv)
        from petsc4py import PETSc
    except ImportError as exc:
        raise ImportError(f"petsc4py is not installed ({exc}); {INSTALL_HINT}") from None
    return PETSc


def resolve(comm) -> tuple[Any | None, str]:
    """The communicator a solve runs on and how it was chosen: `comm` when given, None (serial)
    when it is False, else ``MPI.COMM_WORLD`` when this process was started under an MPI
    launcher, else None. Started under a launcher without mpi4py, ImportError on every rank."""
    if comm is False:
        return None, "serial"
    if comm is not None:
        if not all(hasattr(comm, name) for name in ("Get_rank", "Get_size", "allgather")):
            raise TypeError(f"comm must be an mpi4py communicator, got {type(comm).__name__}")
        return comm, "given"
    variable = launcher_variable()
    if variable is None:
        return None, "serial"
    return mpi().COMM_WORLD, f"MPI.COMM_WORLD, picked up ({variable} is set: started under an MPI launcher)"


#: exception classes re-raised by name on the ranks where another rank failed
_RERAISED = {
    cls.__name__: cls
    for cls in (
        ValueError,
        TypeError,
        MemoryError,
        ImportError,
        errors.SphkitError,
        errors.SingularSystemError,
        errors.InsufficientNeighboursError,
        errors.ConvergenceError,
        errors.StabilityError,
    )
}


def collectively(comm, fn: Callable[..., T], *args, **kwargs) -> T:
    """``fn(*args, **kwargs)`` on every rank of `comm`; when it raises on any rank, every rank
    raises: the failing rank its own exception, the others the same class (ValueError,
    MemoryError, the sphkit errors; SphkitError otherwise) saying which rank failed and why. So
    one rank's failure never leaves the others waiting in a collective call."""
    failure: Exception | None = None
    try:
        value = fn(*args, **kwargs)
    except Exception as exc:  # every rank must hear of it, whatever it is
        failure = exc
    reports = comm.allgather(None if failure is None else (type(failure).__name__, str(failure)))
    if failure is not None:
        raise failure
    for rank, report in enumerate(reports):
        if report is not None:
            name, message = report
            raise _RERAISED.get(name, errors.SphkitError)(f"rank {rank} of {len(reports)} failed: {name}: {message}")
    return value
