"""Allocations too large for the process are MemoryError, never an abort: each case runs in a
child process under an address-space limit (``resource.RLIMIT_AS``) and must print the
MemoryError it caught and exit normally (an infallible Rust allocation that fails aborts the
process with "memory allocation of N bytes failed")."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

# Sizes relative to what the limit leaves once the extension is loaded and its thread pool
# started. Under a 1 GB limit the allocator reserves no large arena up front, so every large
# allocation of the child counts against the limit.
PRELUDE = """
import resource
LIMIT = {limit} << 20
resource.setrlimit(resource.RLIMIT_AS, (LIMIT, resource.RLIM_INFINITY))
import numpy as np, sphkit
from sphkit import _native


def free_bytes():
    with open("/proc/self/status") as f:
        return LIMIT - next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmSize"))


def csr(nnz, n=1000):
    indptr = np.linspace(0, nnz, n + 1).astype(np.int64)
    return indptr, np.tile(np.arange(n, dtype=np.int64), nnz // n), np.ones(nnz)


_native.stack_rows(1000, 1000, [], base=csr(100_000))  # the pool's threads, the allocator's first pages
"""

CASES = {
    # 5e7 points in 1D with radius 1e-8: the cell list's buffers (1e8 cells) exceed 3 GB
    "cell list": (
        3072,
        """
        x = np.random.default_rng(0).random(50_000_000)
        sphkit.neighbours(x, 1e-8)
        """,
    ),
    # the particles' copy (the binding's) needs as much again as the caller's array
    "particles copy": (
        1024,
        """
        x = np.random.default_rng(0).random(int(free_bytes() / 1.8 / 8))
        _native.Particles(x.reshape(-1, 1))
        """,
    ),
    # a CSR matrix whose indices and values each take a little over a quarter of the room: the
    # copy of its indices fits, the copy of its values does not (matrix_from_numpy)
    "matrix copy": (
        1024,
        """
        base = csr(int(free_bytes() / 3.75 / 8) // 1000 * 1000)
        _native.stack_rows(1000, 1000, [], base=base)
        """,
    ),
}


@pytest.mark.parametrize("case", CASES)
def test_an_allocation_too_large_for_the_process_is_a_memory_error(case):
    limit, body = CASES[case]
    code = PRELUDE.format(limit=limit) + (
        "try:\n" + textwrap.indent(textwrap.dedent(body), "    ") + "    print('fitted')\n"
        "except MemoryError as e:\n"
        "    print('MemoryError', e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.startswith("MemoryError") and "memory" in out.stdout, out.stdout


def test_free_cached_memory_hands_the_cores_freed_memory_back_to_the_system():
    """An operator's memory, freed, stays with sphkit's allocator (for its own reuse, which
    numpy, scipy and PETSc cannot use) until free_cached_memory hands it back: the process's
    resident memory falls by most of what the operator and its neighbour lists held."""
    code = textwrap.dedent(
        """
        import numpy as np, sphkit
        from sphkit.operators import Assembly

        def resident():
            with open("/proc/self/statm") as f:
                return int(f.read().split()[1]) * 4096

        n = 600
        x = (np.arange(n) + 0.5) / n
        points = np.stack(np.meshgrid(x, x, indexing="ij"), -1).reshape(-1, 2)
        assembly = Assembly(points, np.full(n * n, 1 / n**2), sphkit.kernels.kernel("wendland_c4", 2), 2.0 / n)
        L = assembly.reproducing(second=(1.0, 1.0, 1.0), first=np.zeros(3), value=0.0, degree=3)
        held = 16 * L.nnz
        del assembly, L
        before = resident()
        sphkit.free_cached_memory()
        print(held, before - resident())
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    held, returned = map(int, out.stdout.split())
    assert returned > held, (held, returned)
