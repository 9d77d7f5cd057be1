"""Dynamic time warping (numba): how far a stroke's shape is from the ideal minimum-jerk stroke
(strokes.ideal_distance: the ``dtw`` feature and the ``distance`` the node reports)."""
from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, fastmath=True)
def dtw_distance(a: np.ndarray, b: np.ndarray, band: int) -> float:
    """Path-length-normalised DTW distance between (n, 3) and (m, 3) with a Sakoe-Chiba band."""
    n, m = a.shape[0], b.shape[0]
    inf = 1e18
    cost = np.full((n + 1, m + 1), inf)
    steps = np.zeros((n + 1, m + 1))
    cost[0, 0] = 0.0
    for i in range(1, n + 1):
        lo = max(1, i - band)
        hi = min(m, i + band)
        for j in range(lo, hi + 1):
            dx = a[i - 1, 0] - b[j - 1, 0]
            dy = a[i - 1, 1] - b[j - 1, 1]
            dz = a[i - 1, 2] - b[j - 1, 2]
            d = np.sqrt(dx * dx + dy * dy + dz * dz)
            best = cost[i - 1, j - 1]
            s = steps[i - 1, j - 1]
            if cost[i - 1, j] < best:
                best = cost[i - 1, j]
                s = steps[i - 1, j]
            if cost[i, j - 1] < best:
                best = cost[i, j - 1]
                s = steps[i, j - 1]
            cost[i, j] = best + d
            steps[i, j] = s + 1.0
    return cost[n, m] / steps[n, m]
