"""The four walls of the box (planes x = 0, x = W, y = 0, y = H): their spring-dashpot
force on a particle, and the test for a particle outside the box or non-finite."""

from __future__ import annotations

from numba import njit


@njit(inline="always")
def _wall_force(i, pos, vel, radius, k, gamma, width, height, f):
    """f[i] = the walls' force on particle i, which its contact sum starts from. The
    normal points into the box; ξ̇ = −v·n̂."""
    r = radius[i]
    for a in range(2):
        top = width if a == 0 else height
        w = 0.0
        xi = r - pos[i, a]
        if xi > 0.0:
            w += k * xi - gamma * vel[i, a]
        xi = pos[i, a] + r - top
        if xi > 0.0:
            w -= k * xi + gamma * vel[i, a]
        f[i, a] = w


@njit(inline="always")
def _outside(i, pos, width, height):
    """1 if particle i is outside the box or non-finite ("not inside" catches NaN)."""
    x = pos[i, 0]
    y = pos[i, 1]
    return 0 if (x >= 0.0 and x <= width and y >= 0.0 and y <= height) else 1


@njit(inline="always")
def _first_outside(pos, width, height):
    """The first particle that is outside the box or non-finite, or −1."""
    for i in range(pos.shape[0]):
        if _outside(i, pos, width, height):
            return i
    return -1
