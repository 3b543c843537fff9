"""The figure of one solve: the particles with their boundary parts and normals, the solution,
and the error where the exact solution is known (3D: the particles near the middle z slice)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._plot import figure, save


def plot_solution(result, parts: tuple[str, ...], path: Path, title: str = "") -> Path:
    """Write the figure of `result` (a :class:`sphkit.bvp.BvpResult` of a 2D or 3D problem
    whose boundary parts are `parts`) to `path`."""
    ps = result.particles
    points, dim = ps.points, ps.points.shape[1]
    if dim == 1:
        raise ValueError("--plot draws 2D and 3D problems; 1D solutions are curves: use --json and plot u")
    nodes = ps.boundary_nodes(parts)
    keep = np.ones(len(points), dtype=bool)
    where = ""
    if dim == 3:  # the slab one spacing either side of the middle z
        mid = 0.5 * (points[:, 2].min() + points[:, 2].max())
        keep = np.abs(points[:, 2] - mid) <= ps.spacing
        where = f" (|z - {mid:.3g}| <= {ps.spacing:.3g})"
    panels = 3 if result.exact is not None else 2
    fig, axes = figure(1, panels, figsize=(5.2 * panels, 4.6))
    ax = axes[0]
    ax.scatter(*points[keep, :2].T, s=2, c="0.6", lw=0, label="interior")
    on = keep[nodes.index]
    length = 2.5 * ps.spacing
    for k, name in enumerate(nodes.parts):
        sel = on & (nodes.part == k)
        p, n = points[nodes.index[sel], :2], nodes.normals[sel, :2]
        ax.scatter(*p.T, s=6, label=name)
        ax.quiver(*p.T, *(length * n).T, angles="xy", scale_units="xy", scale=1, width=0.002, alpha=0.6)
    ax.set(title=f"particles and outward normals{where}", aspect="equal")
    ax.legend(fontsize=7, markerscale=2, loc="upper right")
    shown = [("u", result.u, "viridis")]
    if result.exact is not None:
        shown.append(("|error|", np.abs(result.u - result.exact), "magma"))
    for ax, (label, values, cmap) in zip(axes[1:], shown, strict=True):
        v, low = values[keep], None
        if label == "|error|":
            # six decades under the largest: the Dirichlet rows' zeros would stretch the scale
            top = np.log10(max(float(v.max()), 1e-300))
            v, low, label = np.log10(np.maximum(v, 1e-300)), top - 6, "log10 |error|"
        art = ax.scatter(*points[keep, :2].T, c=v, s=4, cmap=cmap, lw=0, vmin=low)
        fig.colorbar(art, ax=ax, shrink=0.85)
        ax.set(title=label + where, aspect="equal")
    summary = f"{len(points)} particles ({len(np.unique(nodes.index))} on the boundary), {dim}D"
    if result.errors:
        summary += f"; max |error| {result.errors['max']:.2e}, l2 {result.errors['l2']:.2e}"
    fig.suptitle(f"{title}\n{summary}" if title else summary, fontsize=10)
    return save(fig, Path(path))
