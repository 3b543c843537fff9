"""The test problems: the paper's f'' = sin x, and manufactured ones that are not eigenfunctions."""

from __future__ import annotations

import math

import numpy as np

from ...bvp import Condition, Problem

E_PI = math.exp(math.pi)


def paper_problem() -> Problem:
    """f'' = sin x on (0, pi), f(0) = f(pi) = 0; f = -sin x, an eigenfunction of d^2/dx^2."""
    return Problem(
        1,
        [(0.0, math.pi)],
        rhs=lambda p: np.sin(p[:, 0]),
        boundary={"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 0.0)},
        exact=lambda p: -np.sin(p[:, 0]),
        name="sin",
    )


def exp_problem() -> Problem:
    """f'' = e^x on (0, pi), f(0) = f(pi) = 0; f = e^x - 1 - (e^pi - 1) x / pi."""
    return Problem(
        1,
        [(0.0, math.pi)],
        rhs=lambda p: np.exp(p[:, 0]),
        boundary={"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 0.0)},
        exact=lambda p: np.exp(p[:, 0]) - 1 - (E_PI - 1) * p[:, 0] / math.pi,
        name="exp",
    )


def mixed_problem() -> Problem:
    """f'' = -cos(x) + 2 on (0, pi) with f(0) = 1 and f'(pi) = 2 pi (Neumann right end);
    f = cos x + x^2: non-zero boundary values, not an eigenfunction."""
    return Problem(
        1,
        [(0.0, math.pi)],
        rhs=lambda p: -np.cos(p[:, 0]) + 2,
        boundary={"left": Condition("dirichlet", 1.0), "right": Condition("neumann", 2 * math.pi)},
        exact=lambda p: np.cos(p[:, 0]) + p[:, 0] ** 2,
        name="mixed",
    )


PROBLEMS = {"sin": paper_problem, "exp": exp_problem, "mixed": mixed_problem}
