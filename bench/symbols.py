"""Which kernel, degree and h give a corrected Laplacian whose lattice symbol is <= 0.

For every kernel, degree (3, 5, 7), h/dx (1.3 to 5) and dimension (1, 2, 3), the largest value
of the interior stencil's symbol away from theta = 0 (:func:`sphkit.stencil_symbol`; it must be
<= 0) and its weakest high-frequency response, -S / |theta|^2 at the worst frequency with some
theta_a >= pi/2 (1 for the exact Laplacian, about 0 for a near-null mode).

    PYTHONPATH=python python bench/symbols.py [--dims 1 2]

Prints one Markdown table per dimension: "ok" where the symbol is <= 0, else its largest value.
No timing: the symbol is exact.
"""

from __future__ import annotations

import argparse

import sphkit

HS = (1.3, 2.0, 2.5, 3.0, 3.5, 5.0)
DEGREES = (3, 5, 7)


def cell(kernel: str, degree: int, h: float, dim: int) -> str:
    try:
        sym = sphkit.stencil_symbol(kernel, degree, h, dim)
    except (ValueError, sphkit.SphkitError):
        return "n/a"
    return "ok" if sym.stable else f"+{sym.largest:.1e}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dims", type=int, nargs="+", default=[1, 2, 3])
    args = ap.parse_args()
    kernels = [k for k in sphkit.KERNELS if k != "w_eps"]
    for dim in args.dims:
        print(f"\n### {dim}D: largest symbol value (ok: <= 0)\n")
        print("| kernel | degree | " + " | ".join(f"h = {h:g} dx" for h in HS) + " |")
        print("|---|---|" + "---|" * len(HS))
        for kernel in kernels:
            for degree in DEGREES:
                print(f"| {kernel} | {degree} | " + " | ".join(cell(kernel, degree, h, dim) for h in HS) + " |")


if __name__ == "__main__":
    main()
