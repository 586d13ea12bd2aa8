"""The four walls of the box (planes x = 0, x = W, y = 0, y = H): their spring-dashpot
force on a particle, and the test for a particle outside the box or non-finite."""

from __future__ import annotations

from numba import njit


@njit(inline="always")
def _wall_gap(i, w, pos, radius, width, height):
    """Wall w of particle i (0: x = 0, 1: x = W, 2: y = 0, 3: y = H): (its axis a, the
    sign of its normal along a, which points into the box, and the overlap ξ, m)."""
    a = w // 2
    if w % 2 == 0:
        return a, 1.0, radius[i] - pos[i, a]
    return a, -1.0, pos[i, a] + radius[i] - (width if a == 0 else height)


@njit(inline="always")
def _wall_normal(i, w, pos, vel, radius, k, g, width, height):
    """Wall w's contact with particle i: (axis a, the sign of n̂ along it, the overlap ξ
    (m), and the normal force k ξ + γ ξ̇ (N), ξ̇ = −v·n̂, γ = ``g`` kg/s, which holds
    where ξ > 0). Written once: the frictionless walls and friction's take it."""
    a, sign, xi = _wall_gap(i, w, pos, radius, width, height)
    return a, sign, xi, k * xi - g * sign * vel[i, a]


@njit(inline="always")
def _walls_into(i, pos, vel, radius, k, g, width, height, f):
    """Add the walls' normal spring-dashpot force on particle i into f[i], along each
    wall's normal n̂ it overlaps (:func:`_wall_normal`)."""
    for w in range(4):
        a, sign, xi, fn = _wall_normal(i, w, pos, vel, radius, k, g, width, height)
        if xi > 0.0:
            f[i, a] += sign * fn


@njit(inline="always")
def _wall_force(i, pos, vel, radius, k, gamma, width, height, f):
    """f[i] = the walls' force on particle i, which its contact sum starts from."""
    f[i, 0] = 0.0
    f[i, 1] = 0.0
    _walls_into(i, pos, vel, radius, k, gamma, width, height, f)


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
