"""A bed drag law inside the kernel: re-linearised every n steps as F = K (u_t − v),
K in kg/s and K u_t joining the body forces (N)."""

from __future__ import annotations

import numpy as np
from numba import njit

from ...drag import _bed_coefficients_into


@njit(cache=True)
def _bed_work(f_body, vnx, vny):
    """Work arrays of a bed-drag kernel, allocated once per call."""
    n = f_body.shape[0]
    return (
        np.empty_like(f_body),
        np.empty(n),
        np.empty((n, 2)),
        np.zeros((n, 2)),
        np.zeros((vny + 1, vnx + 1)),
        np.empty(n, np.int64),
        np.empty(n, np.int64),
        np.empty(n),
        np.empty(n),
    )


@njit(cache=True)
def _bed_refresh(
    pos,
    vel,
    f_body,
    diameter,
    law,
    rho,
    mu,
    ux,
    uy,
    width,
    height,
    vnx,
    vny,
    model,
    grid,
    i0,
    j0,
    tx,
    ty,
    kd,
    target,
    f0,
    place,
):
    """Re-linearise the bed law as F = K (u_t − v): K into ``kd``, and K u_t added to the body forces into ``f0``."""
    _bed_coefficients_into(
        pos,
        vel,
        diameter,
        law,
        rho,
        mu,
        ux,
        uy,
        width,
        height,
        vnx,
        vny,
        model,
        grid,
        i0,
        j0,
        tx,
        ty,
        kd,
        target,
        place,
    )
    for i in range(pos.shape[0]):
        f0[i, 0] = f_body[i, 0] + kd[i] * target[i, 0]
        f0[i, 1] = f_body[i, 1] + kd[i] * target[i, 1]
