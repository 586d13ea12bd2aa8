"""The one pair walk (spring_dashpot.pairs.pair_walk) and the kernels made from it:
the unequal-pair rule's and friction's forces against brute force over all pairs,
and the pair functions it refuses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pymunkbed.engines.spring_dashpot.cells import cell_work
from pymunkbed.engines.spring_dashpot.contacts import TANGENTIAL, contact_forces_friction, contact_forces_rule
from pymunkbed.engines.spring_dashpot.pairs import pair_walk

# μ this low, so that some contacts slide and some stick on their first step.
K, GCOEF, MU, DT = 2000.0, 0.4, 0.002, 1e-4


def mixed_state(n=300, width=0.15, height=0.12, seed=3):
    """Discs of two sizes and densities, overlapping each other and the walls, moving
    and spinning at random."""
    rng = np.random.default_rng(seed)
    radius = np.where(rng.random(n) < 0.5, 0.004, 0.007)
    mass = np.where(radius > 0.005, 2500.0, 1000.0) * math.pi * (2 * radius) ** 3 / 6
    pos = np.column_stack([rng.uniform(0, width, n), rng.uniform(0, height, n)])
    vel = rng.normal(0, 0.5, (n, 2))
    spin = rng.normal(0, 50.0, n)
    gwall = GCOEF * np.sqrt(mass)  # a wall is a pair with m* = m
    return pos, vel, spin, radius, mass, gwall


def grid(radius, width, height):
    reach = 2 * radius.max()
    nx, ny = max(1, int(width / reach)), max(1, int(height / reach))
    cell = max(width / nx, height / ny)
    nx, ny = math.ceil(width / cell), math.ceil(height / cell)
    return cell, nx, ny, cell_work(nx, ny, len(radius))


def brute_pairs(pos, radius):
    i, j = np.triu_indices(len(radius), 1)
    d = pos[i] - pos[j]
    r = np.linalg.norm(d, axis=1)
    hit = r < radius[i] + radius[j]
    return i[hit], j[hit], d[hit] / r[hit, None], radius[i[hit]] + radius[j[hit]] - r[hit]


def wall_normals(pos, radius, width, height):
    """(particle, axis, sign of n̂ along it, overlap ξ) for every wall contact."""
    out = []
    for axis, top in ((0, width), (1, height)):
        for sign, xi in ((1.0, radius - pos[:, axis]), (-1.0, pos[:, axis] + radius - top)):
            for p in np.flatnonzero(xi > 0):
                out.append((p, axis, sign, xi[p]))
    return out


@pytest.mark.parametrize("width,height", [(0.15, 0.12), (0.6, 0.03)])
def test_the_rule_kernel_is_brute_force_with_gamma_from_each_pairs_reduced_mass(width, height):
    pos, vel, _, radius, mass, gwall = mixed_state(width=width, height=height)
    cell, nx, ny, work = grid(radius, width, height)
    f = np.zeros_like(pos)
    count = contact_forces_rule(pos, vel, radius, mass, K, GCOEF, gwall, width, height, cell, nx, ny, *work, f)
    ref = np.zeros_like(pos)
    i, j, n, xi = brute_pairs(pos, radius)
    gamma = GCOEF * np.sqrt(mass[i] * mass[j] / (mass[i] + mass[j]))
    fn = K * xi - gamma * ((vel[i] - vel[j]) * n).sum(axis=1)
    np.add.at(ref, i, fn[:, None] * n)
    np.add.at(ref, j, -fn[:, None] * n)
    for p, a, sign, x in wall_normals(pos, radius, width, height):
        ref[p, a] += sign * (K * x - gwall[p] * sign * vel[p, a])
    assert count == len(i) > 50
    assert np.abs(f - ref).max() <= 1e-12 * np.abs(ref).max()
    assert np.abs(f.sum(axis=0) - ref.sum(axis=0)).max() <= 1e-9 * np.abs(ref).max()


def test_the_friction_kernel_is_brute_force_on_a_contacts_first_step():
    """No history yet: δ = v_t dt, F_t = −(k_t δ + γ_t v_t) capped at μ F_n, each pair's
    torque −R F_t on both; and each contact's δ is kept by its lower particle."""
    width, height = 0.15, 0.12
    pos, vel, spin, radius, mass, gwall = mixed_state()
    cell, nx, ny, work = grid(radius, width, height)
    n_p, slots = len(radius), 12
    f, torque = np.zeros_like(pos), np.zeros(n_p)
    slot_j, slot_d = np.full((n_p, slots), -1, np.int64), np.zeros((n_p, slots))
    new_j, new_d = slot_j.copy(), slot_d.copy()
    wall_d, overflow = np.zeros((n_p, 4)), np.zeros(1, np.int64)
    count = contact_forces_friction(
        pos, vel, spin, radius, mass, K, GCOEF, gwall, MU, DT, width, height, cell, nx, ny, *work,
        f, torque, slot_j, slot_d, new_j, new_d, wall_d, overflow,
    )  # fmt: skip
    ref, ref_t = np.zeros_like(pos), np.zeros(n_p)
    kt = TANGENTIAL * K
    i, j, n, xi = brute_pairs(pos, radius)
    t = np.column_stack([-n[:, 1], n[:, 0]])
    gamma = GCOEF * np.sqrt(mass[i] * mass[j] / (mass[i] + mass[j]))
    rel = vel[i] - vel[j]
    fn = K * xi - gamma * (rel * n).sum(axis=1)
    vt = (rel * t).sum(axis=1) - (spin[i] * radius[i] + spin[j] * radius[j])
    ft = -(kt * vt * DT + TANGENTIAL * gamma * vt)
    cap = MU * np.maximum(fn, 0.0)
    ft = np.clip(ft, -cap, cap)
    fij = fn[:, None] * n + ft[:, None] * t
    np.add.at(ref, i, fij)
    np.add.at(ref, j, -fij)
    np.add.at(ref_t, i, -radius[i] * ft)
    np.add.at(ref_t, j, -radius[j] * ft)
    for p, a, sign, x in wall_normals(pos, radius, width, height):
        tw = np.array([0.0, sign]) if a == 0 else np.array([-sign, 0.0])
        fnw = K * x - gwall[p] * sign * vel[p, a]
        vtw = vel[p] @ tw - spin[p] * radius[p]
        ftw = float(np.clip(-(kt * vtw * DT + TANGENTIAL * gwall[p] * vtw), -MU * max(fnw, 0), MU * max(fnw, 0)))
        ref[p, a] += sign * fnw
        ref[p] += ftw * tw
        ref_t[p] -= radius[p] * ftw
    assert count == len(i) > 50 and overflow[0] == 0
    assert np.abs(f - ref).max() <= 1e-11 * np.abs(ref).max()
    assert np.abs(torque - ref_t).max() <= 1e-11 * np.abs(ref_t).max()
    kept = {(a, int(b)) for a in range(n_p) for b in slot_j[a] if b >= 0}
    assert kept == set(zip(i.tolist(), j.tolist()))  # i < j: the lower particle keeps δ
    sliding = np.abs(-(kt * vt * DT + TANGENTIAL * gamma * vt)) > cap
    assert 0 < sliding.sum() < len(i)  # both regimes are exercised


def test_a_pair_function_with_an_early_return_is_refused():
    def early(i, j, pos, f):
        if i == j:
            return 0
        f[i, 0] += 1.0
        return 1

    with pytest.raises(TypeError, match="a return before the end"):
        pair_walk(early)


def test_a_pair_function_that_assigns_the_walks_names_is_refused():
    def clobbers(i, j, pos, f):
        j = i  # the walk's own partner index: the loop would never end
        f[i, 0] += pos[j, 0]
        return 1

    with pytest.raises(TypeError, match="one of the walk's own names"):
        pair_walk(clobbers)
