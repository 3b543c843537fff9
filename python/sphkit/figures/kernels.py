"""`sphkit kernels`: every kernel and its first three derivatives (the paper's Figs. 1 and 2),
and a table of constants, support and smoothness."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import KERNELS, kernel
from ._plot import caption, figure, save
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


#: where each kernel appears in Chen & Yuan ("An infinity differentiable kernel function and its
#: application in SPH method"); the others are sphkit's, drawn the same way for comparison
PAPER_FIGURE = {
    "gaussian": "The paper's Figure 1(a): Gaussian W_G and its first three derivatives",
    "cubic_bspline": "The paper's Figure 1(b): cubic B-spline W_B and its first three derivatives",
    "w_eps": "The paper's Figure 2: W_eps and its first three derivatives",
}
FULL_NAMES = {
    "gaussian": "Gaussian",
    "cubic_bspline": "cubic B-spline",
    "quintic_spline": "quintic spline",
    "wendland_c2": "Wendland C2",
    "wendland_c4": "Wendland C4",
    "wendland_c6": "Wendland C6",
    "w_eps": "W_eps",
    "bump": "bump",
}
#: the profile f(q), q = ``|x| / h``, as sphkit.kernels documents it (1D forms)
PROFILES = {
    "gaussian": "exp(-q^2), cut at q = 3",
    "cubic_bspline": "2/3 - q^2 + q^3/2 on [0,1), (2-q)^3/6 on [1,2)",
    "quintic_spline": "(3-q)^5 - 6(2-q)^5 + 15(1-q)^5 (truncated powers)",
    "wendland_c2": "(1-t)^3 (1+3t), t = q/2",
    "wendland_c4": "(1-t)^5 (1+5t+8t^2), t = q/2",
    "wendland_c6": "(1-t)^7 (1+7t+19t^2+21t^3), t = q/2",
    "w_eps": "1/(1+q^2) for q <= 1, 0 beyond",
    "bump": "exp(-1/(1-t^2)), t = q/2",
}


def plot_kernel(name: str, out: Path, h: float = 1.0, **options) -> Path:
    """Plot W and its first three derivatives on [-1.15 support h, 1.15 support h] in 1D, titled
    with the paper's figure it reproduces (Figure 1: W_G, W_B; Figure 2: W_eps), the kernel, its
    constant, support and smoothness."""
    k = kernel(name, 1, **options)
    s = k.support * h
    x = np.linspace(-1.15 * s, 1.15 * s, 2001)
    fig, axes = figure(2, 2, figsize=(8, 5.5), sharex=True)
    for order, ax in enumerate(axes.flat):
        # W^(k)(|x|) sign(x)^k: even derivatives are even in x, odd ones odd.
        y = k.derivative(np.abs(x), h, order) * np.where(x < 0, -1.0, 1.0) ** order
        ax.plot(x, y, lw=1.4)
        ax.axhline(0, color="0.6", lw=0.6)
        for edge in (-s, s):
            ax.axvline(edge, color="0.75", lw=0.6, ls=":")
        ax.set_title(LABELS[order], fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("x / h" if name != "w_eps" else "x / eps")
    length = "eps" if name == "w_eps" else "h"
    suffix = "" if not options else ", " + ", ".join(f"{a}={v}" for a, v in options.items())
    head = PAPER_FIGURE.get(name, f"{FULL_NAMES.get(name, name)} and its first three derivatives (not in the paper)")
    if name == "w_eps":
        head += " as printed (c = 4/pi: mass 2)" if options.get("normalisation") == "paper" else " (unit mass)"
    sigma = CONSTANTS.get(name, ("?",))[0]
    if name == "w_eps" and options.get("normalisation") == "paper":
        sigma = "4/pi (printed)"
    smooth = "C^inf" if k.smoothness is None else f"C^{k.smoothness}"
    jump = float(k.derivative(np.array([s * (1 - 1e-12)]), h, 0)[0])
    edge = (
        "continuous at the support edge"
        if k.continuous_at_edge
        else f"NOT continuous at the support edge (W jumps from {jump:.3g} to 0)"
    )
    scale = f" {length}^-{k.h_power}" if k.h_power else ""
    fig.suptitle(
        f"{head}\n{name}{suffix}: 1D, {length} = {h:g}; W = sigma{scale} f(q), q = |x|/{length}, "
        f"f(q) = {PROFILES.get(name, '?')}; sigma = {sigma} = {k.sigma:.6g}",
        fontsize=10,
        y=1.02,
    )
    caption(
        fig,
        f"Support |x| <= {k.support:g} {length} (dotted lines); {smooth} inside the support, {edge}. "
        "Odd derivatives are odd in x, even ones even. "
        + (
            "Chen & Yuan's Figure 1 shows W_G (a) and W_B (b); Figure 2 shows W_eps."
            if name in PAPER_FIGURE
            else "Chen & Yuan's Figures 1 and 2 show W_G, W_B (Figure 1) and W_eps (Figure 2) only."
        ),
        width=115,
    )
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
