"""Tie-point layouts: where the ropes attach to the load, in body coordinates ``(n, 3)``.

The paper uses four corners of a 4 m x 2 m rectangle at height 0.2 m. Redundancy studies
need more ropes: ``rectangle`` spreads n points evenly along that perimeter (the paper's
four corners are not a special case of it: use ``PAPER_TIE_POINTS``), ``ellipse`` on the
inscribed ellipse.
"""

from __future__ import annotations

import numpy as np

from ..errors import ScenarioError


def rectangle(n: int, length: float = 4.0, width: float = 2.0, height: float = 0.2) -> np.ndarray:
    """``n`` points evenly spaced by arc length on a ``length x width`` rectangle ``(n, 3)``,
    starting half a spacing from the (+x, +y) corner, counter-clockwise seen from above."""
    _check(n, length, width)
    perimeter = 2 * (length + width)
    s = (np.arange(n) + 0.5) * perimeter / n
    x0, y0 = length / 2, width / 2
    pts = np.empty((n, 3))
    for k, d in enumerate(s):
        if d < length:
            pts[k, :2] = (x0 - d, y0)
        elif d < length + width:
            pts[k, :2] = (-x0, y0 - (d - length))
        elif d < 2 * length + width:
            pts[k, :2] = (-x0 + (d - length - width), -y0)
        else:
            pts[k, :2] = (x0, -y0 + (d - 2 * length - width))
    pts[:, 2] = height
    return pts


def ellipse(n: int, length: float = 4.0, width: float = 2.0, height: float = 0.2) -> np.ndarray:
    """``n`` points at equal angles on the ellipse with axes ``length x width`` ``(n, 3)``,
    the first at angle pi/n from +x so that n = 4 gives a symmetric rectangle."""
    _check(n, length, width)
    angles = (np.arange(n) + 0.5) * 2 * np.pi / n
    return np.column_stack([0.5 * length * np.cos(angles), 0.5 * width * np.sin(angles),
                            np.full(n, height)])


def _check(n: int, length: float, width: float) -> None:
    if not isinstance(n, int | np.integer) or n < 1:
        raise ScenarioError("layout.count", n, "must be an integer >= 1")
    for name, value in (("layout.length", length), ("layout.width", width)):
        if not value > 0:
            raise ScenarioError(name, value, "must be > 0")
