"""The spring-dashpot engine class: the scene's arrays, the kernels chosen for it, the
threads, the cell sort, checkpoints."""

from __future__ import annotations

import math

import numba
import numpy as np

from ... import contact
from ...drag import BedDrag
from ...errors import Bounds
from ...forces import constant_force
from ...operations import DragRefresh
from .. import register
from ..base import (
    CHECKPOINT,
    EXPLICIT_EULER,
    FRICTION,
    FUSED_DRAG,
    SPECIES,
    THREADS,
    Engine,
    Limits,
    Option,
    contact_dt,
)
from .cells import cell_work, share_work
from .contacts import contact_forces, contact_forces_full, overlapping_pairs
from .history import ContactHistory
from .integrators import (
    DEFAULT_INTEGRATOR,
    INTEGRATOR_CODES,
    INTEGRATORS,
    _advance,
    _advance_bed,
    _advance_bed_full,
    _advance_bed_parallel,
    _advance_full,
    _advance_parallel,
    _drag_factors,
    step_matrix,
)
from .walls import _first_outside

#: With threads = 0, beds from this many particles use every core. A smaller bed's step
#: is so short that waking threads costs more than they give, and on a busy machine a
#: woken thread can wait a scheduler tick: at 10,000 particles 2 threads then ran 20–70
#: times slower than 1, at 100,000 they still ran 1.5 times faster.
PARALLEL_FROM = 20_000


# Steps between re-sorts of the particle arrays by cell, on more than one thread
# (:meth:`SpringDashpotEngine._sort_by_cell`): a sort costs 5-7 steps, 1-1.4 % of these.
SORT_EVERY = 500


# Spin and torque of particles that do not turn (equal and frictionless): no rows.
_NO_SPIN = np.zeros(0)


class SpringDashpotEngine(Engine):
    """The paper's spring-dashpot DEM with a choice of integrator.

    ``dt`` in s; ``integrator`` one of ``"euler"``, ``"semi-implicit-euler"``
    (default), ``"velocity-verlet"``. k (N/m) and γ (kg/s) come from the scene,
    for particle–particle and particle–wall contacts alike.
    """

    section = "spring_dashpot"
    capabilities = frozenset({CHECKPOINT, SPECIES, FRICTION, THREADS, FUSED_DRAG, EXPLICIT_EULER})
    # Measured: 375 B a particle between 1e5 and 1e6 discs (peak resident memory of short
    # runs with samples, benchmarks/RESULTS.md, Memory); with a margin.
    bytes_per_particle = 450.0
    options = (
        Option("dt", "dt_or_auto", "auto", 'time step, s, or "auto": t_c / steps_per_contact', init=False),
        Option(
            "integrator",
            INTEGRATORS,
            DEFAULT_INTEGRATOR,
            "spring-dashpot integrator (default: [spring_dashpot] integrator)",
            flag="--integrator",
        ),
        Option(
            "steps_per_contact",
            "pos",
            50.0,
            'steps per pair contact duration t_c, for dt = "auto"',
            init=False,
            bounds=Bounds(10.0, 1e4),
        ),
        Option(
            "threads",
            "nonnegint",
            0,
            "threads of the force loop (0: every core from "
            f"{PARALLEL_FROM} particles, else 1); results do not depend on it",
            flag="--threads",
            added_later=True,
        ),
    )

    @classmethod
    def integrator_options(cls, integrator: str) -> dict | None:
        return {"integrator": integrator} if integrator in INTEGRATORS else None

    @classmethod
    def default_dt(cls, scene, options: dict, run_dt: float, t_end: float | None = None) -> tuple[float, str]:
        """``[spring_dashpot] dt``, or when it is "auto" t_c / steps_per_contact,
        brought down to the nearest step that lands on ``t_end``."""
        return contact_dt(cls.section, scene, options, t_end)

    @classmethod
    def stability_limits(cls, scene, options: dict) -> Limits:
        integrator = options["integrator"]
        if integrator not in INTEGRATOR_CODES:
            raise ValueError(f"unknown integrator {integrator!r}; known: {', '.join(INTEGRATORS)}")
        return Limits(
            engine=cls.name,
            integrator=integrator,
            wall_thickness=0.0,
            wall_reach=float(scene.radius.min()),
            wall_label="wall plane (centre lost past R)",
            resolves_contacts=True,
            contact_step=lambda omega, zeta, dt: step_matrix(omega, zeta, dt, integrator),
            explicit_drag=integrator == "euler",
        )

    @classmethod
    def fidelity_settings(cls, scene, quick: bool) -> list[dict]:
        """Integrator × steps per pair contact (dt = t_c / n); the finest
        semi-implicit Euler setting is the converged reference."""
        per_contact = (10.0, 20.0, 50.0) if quick else (2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0)
        t_c = scene.contact_duration()
        return [
            {
                "options": {"integrator": i},
                "dt": t_c / n,
                "reference": i == DEFAULT_INTEGRATOR and n == max(per_contact),
            }
            for i in INTEGRATORS
            for n in per_contact
        ]

    @classmethod
    def label(cls, options: dict) -> str:
        return f"{cls.name} {options['integrator']}"

    @classmethod
    def summary_note(cls, summary: dict) -> str:
        # This engine resolves each contact in time: say how finely.
        return f", t_c {summary['contact_duration']:.3g} s = {summary['steps_per_contact']:.3g} steps per contact"

    def __init__(self, scene, dt: float, integrator: str = DEFAULT_INTEGRATOR, threads: int = 0):
        if integrator not in INTEGRATOR_CODES:
            raise ValueError(f"unknown integrator {integrator!r}; known: {', '.join(INTEGRATOR_CODES)}")
        self.scene, self.dt, self.integrator = scene, float(dt), integrator
        n = scene.n
        cores = numba.config.NUMBA_NUM_THREADS
        self.threads = min(int(threads), cores) if threads else (cores if n >= PARALLEL_FROM else 1)
        self._kick, self._drift = np.zeros(n), np.zeros(n)
        self._particle = np.arange(n)  # set_drag's, until the cell list's own (below)
        self._pos = np.ascontiguousarray(scene.positions, dtype=float).copy()
        self._vel = np.ascontiguousarray(scene.velocities, dtype=float).copy()
        self._radius = np.ascontiguousarray(scene.radius, dtype=float)
        self._mass = np.ascontiguousarray(scene.mass, dtype=float)
        self._f0 = np.ascontiguousarray(constant_force(scene.forces, n))
        drag = scene.drag
        # A bed drag law (voidage- and Re-dependent) is re-linearised in the kernel as
        # F = K (u_t − v), K u_t joining the constant force; Stokes drag is linear once
        # and for all.
        varies = isinstance(drag, BedDrag)  # a bed law: its kernel runs here; any other drag is set from outside
        self._f0_body = self._f0.copy()
        if drag is None or varies:
            self.set_drag(np.zeros(n), np.zeros((n, 2)))
        else:
            self.set_drag(*drag.coefficients(self._pos, self._vel))
        self._bed = drag if varies else None
        self._diameter = np.ascontiguousarray(drag.diameter, dtype=float) if varies else None
        self._k, self._gamma = float(scene.stiffness), float(scene.damping)
        # Cells at least one contact reach (2 R_max) wide, so only neighbouring cells interact.
        reach = 2 * float(self._radius.max())
        self._nx = max(1, int(scene.width / reach))
        self._ny = max(1, int(scene.height / reach))
        self._cell = max(scene.width / self._nx, scene.height / self._ny)
        self._nx = max(1, int(math.ceil(scene.width / self._cell)))
        self._ny = max(1, int(math.ceil(scene.height / self._cell)))
        self._cells = cell_work(self._nx, self._ny, n)  # head, nxt, cells, place, number
        self._particle = self._cells[4]  # which particle each row of the arrays holds
        self._fc = np.zeros((n, 2))
        # Unequal masses or friction: the second set of kernels; otherwise today's.
        self._full = None if scene.equal_masses and scene.friction == 0 else ContactHistory(scene)
        if self._full is not None:
            self.threads = 1  # the unequal-pair and friction kernels run on one core
        self._sorts = self.threads > 1  # the parallel kernels keep their rows sorted by cell
        self._shares = share_work(n, self.threads, self._nx)  # and link the cells in one share a thread
        self._sorted, self._since_sort = False, SORT_EVERY
        self._pair_search = None  # overlapping_pairs' own cell list and room, when asked
        self._refresh_contact()

    def set_drag(self, coefficient, fluid_velocity) -> None:
        """Per particle K (N,) in kg/s and u (N, 2) in m/s: F = K (u − v) from now on,
        integrated exactly by the kernel (explicitly under ``"euler"``)."""
        n = self.scene.n
        self._bed = None
        rows = self._particle  # given in the particles' order, kept in the rows'
        self._drag = np.ascontiguousarray(np.broadcast_to(np.asarray(coefficient, dtype=float), (n,))[rows])
        self._uf = np.ascontiguousarray(np.broadcast_to(np.asarray(fluid_velocity, dtype=float), (n, 2))[rows])
        _drag_factors(self._drag, self._mass, self.dt, self._kick, self._drift)

    def fuse(self, operation) -> bool:
        """The scene's own bed-drag refresh runs inside the compiled kernel."""
        return isinstance(operation, DragRefresh) and operation.drag is self.scene.drag and self._bed is not None

    def _refresh_contact(self) -> None:
        """The contact force (and torque) at the current state, into ``_fc``."""
        s, u = self.scene, self._full
        where = (s.width, s.height, self._cell, self._nx, self._ny, *self._cells)
        if u is None:
            contact_forces(self._pos, self._vel, self._radius, self._k, self._gamma, *where, self._fc)
            return
        # On copies of the history: looking at the forces moves no contact on.
        history = (u.slot_j.copy(), u.slot_d.copy(), u.new_j, u.new_d, u.wall_d.copy(), u.overflow.copy())
        contact_forces_full(
            self._pos, self._vel, u.spin, self._radius, self._mass, self._k, u.gcoef, u.gwall, u.mu, self.dt,
            *where, self._fc, u.torque, *history,
        )  # fmt: skip

    def _kernel(self, serial, parallel):
        """The serial kernel, or the parallel one on this engine's threads."""
        if self.threads <= 1:
            return serial
        numba.set_num_threads(self.threads)
        # Each thread takes one equal, contiguous share of every loop (numba's static
        # schedule): the same particles and the same columns of cells every step, so they
        # stay in its cache, and no time goes on handing out chunks (at 64 particles a
        # chunk, a loop over 10,000 spent 20 us on it, as long as its work).
        numba.set_parallel_chunksize(0)
        return parallel

    def advance(self, steps: int) -> str | None:
        if self._bed is None:
            kernel = _advance_full if self._full is not None else self._kernel(_advance, _advance_parallel)
            return self._in_chunks(
                lambda steps: kernel(self._state(), steps, self._motion(self._f0), self._model()), int(steps), 1
            )
        b = self._bed
        # Re-linearise the drag every n steps, n·dt ≤ τ_p/100 (at most 10): K and u_t
        # change on the particles' relaxation time, which is far longer than a contact
        # step, and a refresh every step would cost this engine +66 % a step.
        k_now, _ = b.coefficients(self.positions(), self.velocities())
        tau = float((self.scene.mass / k_now).min())
        refresh = int(min(10, max(1, 0.01 * tau // self.dt)))
        self.drag_refresh = refresh
        if self._full is not None:
            kernel = _advance_bed_full
        else:
            kernel = self._kernel(_advance_bed, _advance_bed_parallel)
        law = b.kernel_args()
        # Chunks of whole refresh periods: the re-linearisations fall on the same steps.
        return self._in_chunks(
            lambda steps: kernel(
                self._state(), steps, self._motion(self._f0_body), self._model(), self._bed_args(law), refresh
            ),
            int(steps),
            refresh,
        )

    def _state(self) -> tuple:
        """What a step changes: (pos, vel, spin, contact force, torque); rows in the
        cell list's order. Read anew for each call: a sort or a restore replaces them."""
        u = self._full
        if u is None:
            return self._pos, self._vel, _NO_SPIN, self._fc, _NO_SPIN
        return self._pos, self._vel, u.spin, self._fc, u.torque

    def _motion(self, f0) -> tuple:
        """The integrator's arguments (see :func:`.integrators._steppers`), under the
        constant force ``f0``: under a bed law the kernel puts its own drag in."""
        u, s = self._full, self.scene
        inertia, turn = (_NO_SPIN, False) if u is None else (u.inertia, u.mu > 0.0)
        code = INTEGRATOR_CODES[self.integrator]
        return (
            self.dt,
            code,
            self._mass,
            inertia,
            f0,
            self._drag,
            self._uf,
            self._kick,
            self._drift,
            s.width,
            s.height,
            turn,
        )

    def _bed_args(self, law: tuple) -> tuple:
        """The bed law's arguments: the diameters (m), the law's own numbers, and each
        particle's row."""
        return (self._diameter, *law, self._cells[3])

    def _model(self) -> tuple:
        """The contact model's arguments, as its kernel takes them (see :mod:`.contacts`)."""
        s, u = self.scene, self._full
        where = (s.width, s.height, self._cell, self._nx, self._ny, *self._cells)
        if u is None:
            return (self._radius, self._k, self._gamma, *where, self._shares)
        history = (u.slot_j, u.slot_d, u.new_j, u.new_d, u.wall_d, u.overflow)
        return (self._radius, self._mass, self._k, u.gcoef, u.gwall, u.mu, self.dt, *where, *history)

    def _in_chunks(self, kernel, steps: int, period: int) -> str | None:
        """Take ``steps`` steps with ``kernel(steps)`` → (bad, taken). On more than one
        thread, in chunks of whole ``period``s, the arrays re-sorted by cell every
        :data:`SORT_EVERY` steps."""
        if not self._sorts:
            bad, self.steps_taken = kernel(steps)
            return self._reason(bad)
        chunk = max(period, SORT_EVERY // period * period)
        done, bad = 0, -1
        while done < steps and bad < 0:
            if self._since_sort >= SORT_EVERY or not self._sorted:
                self._sort_by_cell()
            bad, taken = kernel(min(chunk, steps - done))
            done += taken
            self._since_sort += taken
        self.steps_taken = done
        return self._reason(bad)

    def _sort_by_cell(self) -> None:
        """Store the particles column of cells by column, each from the floor up. A
        thread's share of the pair passes (a range of columns) is then one stretch of
        the arrays, and its share of the update loop too. In the particles' own order a
        lattice fills the box row by row, so each thread's particles lay in one stretch
        per row, between the other thread's: two threads summing pair forces into one
        array so interleaved took 1.4 times as long as into their own copies, while
        sorted they take no longer (``benchmarks/bench_pair_threads.py --sorted``). Only
        the storage moves: each cell's list keeps the particles' order (:func:`_link`),
        so the results stay the same, bit for bit."""
        col = np.clip(self._pos[:, 0] // self._cell, 0, self._nx - 1)
        row = np.clip(self._pos[:, 1] // self._cell, 0, self._ny - 1)
        # Within a cell by particle number, so that the link's lists start in order.
        order = np.argsort((col * self._ny + row) * self.scene.n + self._particle, kind="stable")
        self._reorder(order)
        # Each thread's share: about as many rows, cut where a column of cells begins.
        col, n, bounds = col[order], self.scene.n, self._shares[0]
        shares = bounds.shape[1] - 1
        bounds[1] = [0, *col[[n * t // shares for t in range(1, shares)]], self._nx]
        bounds[0] = np.searchsorted(col, bounds[1])
        bounds[0, -1] = n
        self._sorted, self._since_sort = True, 0

    def _unsort(self) -> None:
        """Rows back in the particles' own order; the next advance sorts them again."""
        if self._sorted:
            self._reorder(self._cells[3].copy())
            self._sorted = False

    def _reorder(self, order: np.ndarray) -> None:
        """Row r of every per-particle array becomes its row order[r]."""
        for name in (
            "_pos",
            "_vel",
            "_fc",
            "_radius",
            "_mass",
            "_f0",
            "_f0_body",
            "_drag",
            "_uf",
            "_kick",
            "_drift",
            "_diameter",
        ):
            rows = getattr(self, name)
            if rows is not None:
                setattr(self, name, np.ascontiguousarray(rows[order]))
        self._particle[:] = self._particle[order]
        self._cells[3][self._particle] = np.arange(self.scene.n)

    def _by_particle(self, rows: np.ndarray) -> np.ndarray:
        """A per-particle array in the particles' own order (a copy)."""
        return rows[self._cells[3]]

    def _reason(self, bad: int) -> str | None:
        """Why the kernel stopped (``bad`` ≥ 0), naming the first particle, in the
        particles' own order, that is outside the box or not finite."""
        if bad < 0:
            return None
        p = self.positions()  # the kernel's ``bad`` is a row; scan again in the particles' order
        bad = int(_first_outside(p, self.scene.width, self.scene.height))
        p = p[bad]
        if not np.isfinite(p).all():
            return f"non-finite position of particle {bad}"
        return f"particle {bad} left the box at ({p[0]:.4g}, {p[1]:.4g}) m"

    def positions(self) -> np.ndarray:
        return self._by_particle(self._pos)

    def overlapping_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """From the engine's own cell list, built in work arrays of its own (the step's
        are left as they are): O(N), a few ms at 10⁶ particles, where a k-d tree
        took 0.4–1.5 s."""
        if self._pair_search is None:
            n = self.scene.n
            self._pair_search = (cell_work(self._nx, self._ny, n), np.empty((3 * n + 16, 2), np.int64))
        work, pairs = self._pair_search
        args = (self._pos, self._radius, self._cell, self._nx, self._ny, *work)
        count = overlapping_pairs(*args, pairs)
        if count > len(pairs):  # denser than three overlaps a disc: room for them all
            pairs = np.empty((count + 16, 2), np.int64)
            self._pair_search = (work, pairs)
            count = overlapping_pairs(*args, pairs)
        who = self._particle[pairs[:count]]  # rows → particles
        return who.min(axis=1), who.max(axis=1)

    def velocities(self) -> np.ndarray:
        return self._by_particle(self._vel)

    def angular_velocities(self) -> np.ndarray:
        """Spin ω (N,), rad/s, counter-clockwise: zero unless the scene has friction."""
        return np.zeros(self.scene.n) if self._full is None else self._full.spin.copy()

    def state(self) -> dict:
        """Positions (m), velocities (m/s), the contact force (N) velocity Verlet starts
        a step from, and the drag K (kg/s) and u (m/s): with them the next step is
        the one an uninterrupted run takes, bit for bit (the cell list is rebuilt
        every step anyway). With unequal pairs or friction, the second set of
        kernels' state too (:meth:`.ContactHistory.state`): spin, torque and contact history."""
        out = {
            "positions": self.positions(),
            "velocities": self.velocities(),
            "contact_force": self._by_particle(self._fc),
            "drag": self._by_particle(self._drag),
            "fluid_velocity": self._by_particle(self._uf),
            "bed": np.array(self._bed is not None),
        }
        if self._full is not None:
            out.update(self._full.state(*self._cells[3:5]))
        return out

    def restore(self, state: dict) -> None:
        self._unsort()
        new = {}
        for name, now in (
            ("positions", self._pos),
            ("velocities", self._vel),
            ("contact_force", self._fc),
            ("drag", self._drag),
            ("fluid_velocity", self._uf),
        ):
            value = np.ascontiguousarray(state[name], dtype=float).copy()
            if value.shape != now.shape:
                raise ValueError(f"checkpoint {name} has shape {value.shape}, this engine {now.shape}")
            new[name] = value
        # Checked before anything is taken: a state that does not fit leaves the engine as it was.
        full = None if self._full is None else self._full.checked(state)
        self._pos, self._vel, self._fc = new["positions"], new["velocities"], new["contact_force"]
        self._drag, self._uf = new["drag"], new["fluid_velocity"]
        # The exact drag's factors follow K: set_drag may have changed it since the start.
        _drag_factors(self._drag, self._mass, self.dt, self._kick, self._drift)
        if not bool(state["bed"]):
            self._bed = None  # set_drag had taken over from the bed law
        if full is not None:
            self._full.restore(full, *self._cells[3:5])

    def contact_forces(self) -> np.ndarray:
        """Contact forces (N, 2), N, at the current state."""
        self._refresh_contact()
        return self._by_particle(self._fc)

    def info(self) -> dict:
        s = self.scene
        t_c = s.contact_duration()
        m = float(s.mass.min())
        return {
            "integrator": self.integrator,
            "contact_duration": t_c,
            "contact_duration_wall": contact.contact_duration(s.stiffness, s.damping, m),
            "steps_per_contact": t_c / self.dt,
            "omega0_dt_wall": math.sqrt(s.stiffness / m) * self.dt,
            "dashpot_clipped": False,
            "drag": ("explicit" if self.integrator == "euler" else "exact")
            + (
                f", {self._bed.law} re-linearised every {getattr(self, 'drag_refresh', 1)} steps"
                if self._bed is not None
                else ""
            ),
            "cell_size_m": self._cell,
            "cells": [self._nx, self._ny],
            "threads": self.threads,
            "numba_version": numba.__version__,
            # Only scenes that need the second set of kernels say so: a paper scene's summary is as it was.
            **({} if self._full is None else self._full.info()),
        }


register("spring-dashpot", SpringDashpotEngine)
