"""`sphkit kernels`: every kernel and its first three derivatives (the paper's Figs. 1 and 2),
and a table of constants, support and smoothness."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import KERNELS, kernel
from ._plot import figure, save
from .tables import markdown, write_csv

# Closed forms of sigma (W = sigma h^-p f(q)) per dimension, as the docs state them.
CONSTANTS = {
    "gaussian": ("pi^-1/2", "1/pi", "pi^-3/2"),
    "cubic_bspline": ("1", "15/(7 pi)", "3/(2 pi)"),
    "quintic_spline": ("1/120", "7/(478 pi)", "1/(120 pi)"),
    "wendland_c2": ("5/8", "7/(4 pi)", "21/(16 pi)"),
    "wendland_c4": ("3/4", "9/(4 pi)", "495/(256 pi)"),
    "wendland_c6": ("55/64", "39/(14 pi)", "1365/(512 pi)"),
    "w_eps": ("2/pi", "1/(pi ln 2)", "1/(4 pi - pi^2)"),
    "bump": ("1/mass (quadrature)",) * 3,
}
LABELS = ("W", "dW/dx", "d²W/dx²", "d³W/dx³")


def plot_kernel(name: str, out: Path, h: float = 1.0, **options) -> Path:
    """Plot W and its first three derivatives on [-support h, support h] in 1D."""
    k = kernel(name, 1, **options)
    s = k.support * h
    x = np.linspace(-1.15 * s, 1.15 * s, 2001)
    fig, axes = figure(2, 2, figsize=(8, 5.5), sharex=True)
    for order, ax in enumerate(axes.flat):
        # W^(k)(|x|) sign(x)^k: even derivatives are even in x, odd ones odd.
        y = k.derivative(np.abs(x), h, order) * np.where(x < 0, -1.0, 1.0) ** order
        ax.plot(x, y, lw=1.4)
        ax.axhline(0, color="0.6", lw=0.6)
        ax.set_title(LABELS[order], fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("x / h")
    suffix = "" if not options else " " + ", ".join(f"{a}={v}" for a, v in options.items())
    fig.suptitle(f"{name}{suffix} (1D, h = {h:g})")
    return save(fig, out)


def constants_rows() -> list[dict]:
    """One row per kernel and dimension: constant, support, smoothness, continuity at the edge."""
    rows = []
    for name in KERNELS:
        for dim in (1, 2, 3):
            k = kernel(name, dim)
            rows.append(
                {
                    "kernel": name,
                    "dim": dim,
                    "sigma": CONSTANTS[name][dim - 1],
                    "sigma_value": repr(k.sigma),
                    "support_h": k.support,
                    "smoothness": "C^inf" if k.smoothness is None else f"C^{k.smoothness}",
                    "continuous_at_edge": k.continuous_at_edge,
                }
            )
    return rows


def write_kernel_report(out: str | Path) -> list[Path]:
    """Write one PNG per kernel plus constants.csv and constants.md into `out`."""
    out = Path(out)
    paths = [plot_kernel(name, out / f"kernel_{name}.png") for name in KERNELS]
    paths.append(plot_kernel("w_eps", out / "kernel_w_eps_paper.png", normalisation="paper"))
    rows = constants_rows()
    paths.append(write_csv(rows, out / "constants.csv"))
    md = out / "constants.md"
    md.write_text("# Kernel constants\n\nW(r, h) = sigma h^-d f(r/h); support in units of h.\n\n" + markdown(rows))
    paths.append(md)
    return paths
