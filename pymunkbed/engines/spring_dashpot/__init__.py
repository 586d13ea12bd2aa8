"""The paper's own model (Eq. 1–12): linear spring-dashpot contacts, explicit forces.

Contact (Eq. 3–5), between particles and against the four walls (planes
x = 0, x = W, y = 0, y = H, with m* = m):

    ξ = max(0, R_i + R_j − r_ij),  F_i = (k ξ + γ dξ/dt) r̂_ij,  F_j = −F_i.

The dashpot is not clipped: a contact lasts while ξ > 0, so the force may pull
just before separation. That is the case in which e = exp(−ζπ/√(1−ζ²)) holds
exactly (see :mod:`pymunkbed.contact`).

Integrators (``integrator``):

- ``"euler"``: the paper's Eq. 12, explicit; x and v both advance with values
  at t, drag included as an explicit force.
- ``"semi-implicit-euler"``: v first, then x with the new v (Chipmunk's scheme).
- ``"velocity-verlet"``: kick–drift–kick; the drift solves gravity, buoyancy
  and drag exactly, so without drag it is plain velocity Verlet. Its positions
  then match semi-implicit Euler's (both are Störmer–Verlet); its velocities are
  the ones at the same time as the positions.

In the last two the linear Stokes drag is integrated exactly over each step
(:func:`pymunkbed.forces.exact_drag_velocity`), so τ_p ~ dt stays stable.

The whole step loop runs in one numba kernel; neighbours come from a cell list
rebuilt every step (O(N)). Each pair is computed once; the pairs go in two passes
over blocks of cell columns, so the force loop runs on every core (``threads``)
and its result does not depend on how many. :func:`contact_forces_reference` is the plain numpy version of the
contact force, kept to check the kernel.

Fluid seam: the kernels take per particle a drag coefficient K (kg/s) and a
fluid velocity u (m/s), F = K (u − v), set by :meth:`SpringDashpotEngine.set_drag`.
A bed drag law is re-linearised inside the kernel every n steps (the fused
:class:`~pymunkbed.operations.DragRefresh`), n·dt ≤ τ_p/100 and n ≤ 10.

The engine is a package, by concern: :mod:`.cells` (the cell list), :mod:`.walls`,
:mod:`.pairs` (the pair walk), :mod:`.contacts` (the contact-force kernels and
their numpy reference), :mod:`.integrators` (the step loops), :mod:`.bed_drag` (a
bed law inside the kernel) and :mod:`.engine` (the class, which registers itself).
"""

from .cells import cell_work, share_work
from .contacts import (
    contact_forces,
    contact_forces_friction,
    contact_forces_full,
    contact_forces_reference,
    contact_forces_rule,
    overlapping_pairs,
)
from .engine import PARALLEL_FROM, SORT_EVERY, SpringDashpotEngine
from .integrators import DEFAULT_INTEGRATOR, INTEGRATORS, step_matrix

__all__ = [
    "SpringDashpotEngine",
    "step_matrix",
    "INTEGRATORS",
    "DEFAULT_INTEGRATOR",
    "PARALLEL_FROM",
    "SORT_EVERY",
    "cell_work",
    "share_work",
    "contact_forces",
    "contact_forces_reference",
    "contact_forces_rule",
    "contact_forces_friction",
    "contact_forces_full",
    "overlapping_pairs",
]


def _drop_stale_kernels() -> None:
    """numba keys a cached kernel on its own file's stamp alone, but these kernels
    inline code from the package's other files (the walk, the walls, the cells): a
    change there would leave them cached as they were. So every cached kernel of the
    package is flushed whenever any of its sources changed since the caches were
    written (their digest is kept beside them)."""
    import hashlib
    from pathlib import Path

    from numba.core.dispatcher import Dispatcher

    from . import bed_drag, cells, contacts, integrators, pairs, walls

    here = Path(__file__).parent
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sorted(here.glob("*.py")))).hexdigest()
    kernels: dict[str, list] = {}
    for module in (bed_drag, cells, contacts, integrators, pairs, walls):
        for obj in vars(module).values():
            path = getattr(getattr(obj, "_cache", None), "_cache_path", None)
            if isinstance(obj, Dispatcher) and path:
                kernels.setdefault(path, []).append(obj)
    for path, found in kernels.items():
        stamp = Path(path) / "spring_dashpot.sources"
        try:
            if stamp.read_text() == digest:
                continue
        except OSError:
            pass
        for kernel in found:
            kernel._cache.flush()
        try:
            stamp.write_text(digest)
        except OSError:
            pass  # a read-only cache: numba then compiles afresh each time anyway


_drop_stale_kernels()
