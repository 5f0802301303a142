"""
The chi-square distribution's upper quantile without scipy (``scipy.stats`` imports in ~1 s).

The survival function of an integer number of degrees of freedom has a closed form (a Poisson
sum for even ``k``, ``erfc`` plus a half-integer sum for odd ``k``); it is decreasing, so the
quantile is found by bisection to the last bit.
"""

from __future__ import annotations

import math

from screw_calib.core.errors import ShapeError


def chi_square_sf(x: float, dof: int) -> float:
    """
    ``P(X > x)`` for ``X`` chi-square distributed with ``dof`` degrees of freedom.

    Parameters
    ----------
    x : float
        Value (>= 0).
    dof : int
        Degrees of freedom (>= 1).

    Returns
    -------
    float
        The upper tail probability in [0, 1].

    """
    if x <= 0.0:
        return 1.0
    half = 0.5 * x
    if dof % 2 == 0:
        # e^-y sum_{i < k/2} y^i / i!
        term, total = 1.0, 1.0
        for i in range(1, dof // 2):
            term *= half / i
            total += term
        return min(1.0, math.exp(-half) * total)
    # erfc(sqrt(y)) + e^-y sum_{i=1}^{(k-1)/2} y^(i-1/2) / Gamma(i+1/2)
    term = math.sqrt(half) / math.gamma(1.5)
    total = 0.0
    for i in range(1, (dof - 1) // 2 + 1):
        if i > 1:
            term *= half / (i - 0.5)
        total += term
    return min(1.0, math.erfc(math.sqrt(half)) + math.exp(-half) * total)


def chi_square_isf(probability: float, dof: int) -> float:
    """
    Upper quantile: the ``x`` with ``P(X > x) = probability``, ``X`` chi-square with ``dof``.

    Parameters
    ----------
    probability : float
        Upper tail probability in (0, 1).
    dof : int
        Degrees of freedom (>= 1).

    Returns
    -------
    float
        The quantile (``scipy.stats.chi2.isf(probability, dof)`` to ~1e-13 relative).

    Raises
    ------
    ShapeError
        If ``probability`` is outside (0, 1) or ``dof`` is not a positive integer.

    """
    if not 0.0 < probability < 1.0:
        raise ShapeError(f'probability: expected a value in (0, 1), got {probability!r}')
    if int(dof) != dof or dof < 1:
        raise ShapeError(f'dof: expected a positive integer, got {dof!r}')
    dof = int(dof)
    low, high = 0.0, float(max(dof, 1))
    while chi_square_sf(high, dof) > probability:
        low, high = high, 2.0 * high
    for _ in range(200):
        middle = 0.5 * (low + high)
        if middle in (low, high):
            break
        if chi_square_sf(middle, dof) > probability:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)
