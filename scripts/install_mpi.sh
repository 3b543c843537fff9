#!/usr/bin/env bash
# The `mpi` extra, for sphkit.distributed: PETSc 3.18 with Open MPI, hypre and SuperLU_DIST from
# Debian's packages, and petsc4py (built against that PETSc, about 4 minutes) and mpi4py into the
# current Python environment.
#
#     bash scripts/install_mpi.sh        (as root, or with sudo for apt-get)
set -euo pipefail
if ! dpkg -s libpetsc-real3.18-dev >/dev/null 2>&1; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libpetsc-real3.18-dev >/dev/null
fi
# the PETSc the package installs: the directory that holds include/petscversion.h
header=$(dpkg -L libpetsc-real3.18-dev | grep '/include/petscversion.h$' | head -n 1)
export PETSC_DIR=${header%/include/petscversion.h}
# petsc4py 3.18 builds with Cython < 3.1, against the environment's numpy (no build isolation)
export PIP_ROOT_USER_ACTION=ignore
python3 -m pip install --quiet "cython<3.1" setuptools wheel numpy
python3 -m pip install --quiet --no-build-isolation "petsc4py==3.18.5" "mpi4py>=3.1"
python3 -c "from petsc4py import PETSc; from mpi4py import MPI; print('petsc4py', PETSc.Sys.getVersion(), 'with', MPI.Get_library_version().splitlines()[0])"
