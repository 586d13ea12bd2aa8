"""The pymunk/Chipmunk2D platform: impulse contacts, batch force pass.

Chipmunk resolves contacts with impulses, not springs. The spring-dashpot
model enters through restitution: each pair kind gets the e that (k_N, γ_N)
give it, and since Chipmunk multiplies two shapes' elasticities, particles get
√e_pair and walls e_wall/√e_pair. The contact rule for unequal pairs
(:mod:`pymunkbed.contact`) fixes e per pair kind, so this product gives it
exactly for every pair of particles, whatever their masses; a rule with one γ
for every pair could not be written as a product (e depends on m*_ij, not on
each particle alone).

Friction: zero for the paper's normal-only contact. With ``[contact] friction``
μ > 0, Chipmunk's Coulomb friction (it multiplies two shapes' frictions too:
particles get √μ, walls μ/√μ) and each body's moment of inertia set to a
sphere's (2/5) m R² rather than ``moment_for_circle``'s disc, ½ m R².

pymunk's length defaults assume pixels; ``collision_slop`` is set from the
particle diameter instead.

Fluid seam: :meth:`PymunkEngine.set_drag` takes per particle K and u and turns
F = K (u − v) into the force that moves v exactly over one step. A bed drag law
(state dependent) is re-linearised every step inside :meth:`advance`: the
:class:`~pymunkbed.operations.DragRefresh` of the scene's drag is fused.
"""

from __future__ import annotations

import pickle
import time

import numpy as np
import pymunk
import pymunk.batch as batch

from .. import contact
from ..drag import BedDrag
from ..errors import Bounds
from ..forces import constant_force, exact_drag_velocity
from ..operations import DragRefresh
from . import register
from .base import CHECKPOINT, FRICTION, FUSED_DRAG, SPECIES, Engine, Limits, Option

#: ``spatial_hash = "auto"`` (the default): Chipmunk's bounding-box tree while the bed
#: is still, and its spatial hash of this cell (in d) from the moment it moves. The
#: tree is the cheaper index at rest; in a moving bed it re-balances every step as
#: particles leave their boxes and grows 8–33 times the hash's cost
#: (benchmarks/bench_spatial_index.py, benchmarks/RESULTS.md).
AUTO_CELL = 2.0
#: The bed has moved once this fraction of its particles is MOVED_DIAMETERS or more
#: from where it started. A bed settling from its lattice moves a particle one
#: diameter at most (the top row's into the gaps below it: measured 1.004 d on the
#: paper's bed); a lifting or bubbling bed passes two within a few hundred steps.
MOVED_FRACTION, MOVED_DIAMETERS = 0.01, 2.0
#: Engine steps between two looks at that (counted from the engine's start, so how a
#: run is cut into chunks, by samples, dumps or checkpoints, never moves the switch).
MOVE_CHECK_EVERY = 100

_IDS = batch.BodyFields.BODY_ID
_GET = batch.BodyFields.POSITION | batch.BodyFields.VELOCITY  # the order is fixed: no ids per step
_SET = batch.BodyFields.FORCE

#: Half the thickness of the four walls, in particle diameters: their inner faces
#: are the box edges, so a fast particle must cross two diameters of wall to escape.
WALL_HALF_THICKNESS = 1.0


def _row_order(space, bodies, buf) -> np.ndarray:
    """For each row of the batch calls (the space's own body order, static body
    included), the particle index of its body, −1 for the static body."""
    batch.get_space_bodies(space, _IDS, buf)
    ids = np.frombuffer(buf.int_buf(), dtype=np.uintp).copy()
    index_of = {b.id: i for i, b in enumerate(bodies)}
    return np.array([index_of.get(int(i), -1) for i in ids])


class PymunkEngine(Engine):
    """Chipmunk's semi-implicit Euler with an impulse solver.

    ``iterations``: Chipmunk solver iterations (default 10).
    ``slop``: allowed overlap before positional correction, as a fraction of the
    particle diameter (default 1e-3, so 1e-5 m for the paper's particles).
    Drag is integrated exactly over each step (see
    :func:`pymunkbed.forces.exact_drag_velocity`), so any dt/τ_p is stable.
    """

    section = "pymunk"
    capabilities = frozenset({CHECKPOINT, SPECIES, FRICTION, FUSED_DRAG})
    # Measured: 3.6 kB a particle between 1e4 and 1e5 discs (a Chipmunk body and shape, and
    # pymunk's Python objects for them; benchmarks/RESULTS.md, Memory); with a margin.
    bytes_per_particle = 4200.0
    options = (
        Option(
            "iterations",
            "posint",
            10,
            "Chipmunk solver iterations per step",
            bounds=Bounds(
                1,
                100,
                refuse_hi=10_000,
                why="a step costs an iteration over every contact, and Chipmunk's solver has converged within about 30",
            ),
        ),
        Option(
            "slop",
            "nonneg",
            1e-3,
            "allowed overlap before positional correction, in particle diameters",
            bounds=Bounds(
                0.0,
                0.1,
                "d",
                refuse_hi=1.0,
                why="an allowed overlap of a diameter lets particles pass through each other",
            ),
        ),
        Option(
            "spatial_hash",
            "nonneg_or_auto",
            "auto",
            'Chipmunk\'s spatial index: "auto" (its bounding-box tree until 1 % of the particles have '
            "moved two diameters, then its spatial hash of 2 d cells), 0 (the tree throughout), or the "
            "hash's cell in particle diameters from the start",
            flag="--spatial-hash",
            added_later=True,
        ),
    )

    @classmethod
    def stability_limits(cls, scene, options: dict) -> Limits:
        wall = 2 * WALL_HALF_THICKNESS * scene.diameter
        return Limits(
            engine=cls.name,
            wall_thickness=wall,
            wall_reach=wall,
            wall_label="wall thickness (2d)",
            resolves_contacts=False,
            contact_step=None,
            explicit_drag=False,
            notes=(
                ("steps_per_contact", " (pymunk's impulse contacts have no t_c limit)"),
                ("restitution", "Chipmunk impulses give e = {pair} pair, {wall} wall at any dt"),
                ("stiffness", "; pymunk has no overlap spring"),
            ),
        )

    @classmethod
    def fidelity_settings(cls, scene, quick: bool) -> list[dict]:
        """Solver iterations × dt (s); Chipmunk's impulses have no contact time to resolve."""
        iterations, dts = ((1, 3, 10), (1e-3, 3e-4)) if quick else ((1, 3, 10, 30), (1e-2, 3e-3, 1e-3, 3e-4, 1e-4))
        return [{"options": {"iterations": it}, "dt": dt} for it in iterations for dt in dts]

    def __init__(self, scene, dt: float, iterations: int = 10, slop: float = 1e-3, spatial_hash="auto"):
        self.scene, self.dt = scene, float(dt)
        self.iterations, self.slop = int(iterations), float(slop)
        # "auto": the tree now, the hash once the bed moves (_watch_motion); a number: that from the start.
        self.auto = spatial_hash == "auto"
        self.spatial_hash = 0.0 if self.auto else float(spatial_hash)
        self.hash_from_step: int | None = None  # where "auto" switched to the hash
        self._engine_steps = 0
        d = scene.diameter
        space = pymunk.Space()
        space.iterations = self.iterations
        space.collision_slop = self.slop * d
        self._use_spatial_index(space)
        space.gravity = (0.0, 0.0)  # gravity comes from the force pass
        self.space = space

        e_pair, e_wall = scene.restitution_pair(), scene.restitution_wall()
        self.e_particle, self.e_wall = contact.chipmunk_elasticities(e_pair, e_wall)
        self.mu_particle, self.mu_wall = contact.chipmunk_frictions(scene.friction)
        sphere = scene.friction > 0  # without friction nothing turns a body: keep the disc's moment
        self.bodies = []
        for r, m, p, v, i_sphere in zip(
            scene.radius, scene.mass, scene.positions, scene.velocities, scene.moment_of_inertia
        ):
            moment = float(i_sphere) if sphere else pymunk.moment_for_circle(float(m), 0, float(r))
            body = pymunk.Body(float(m), moment)
            body.position = (float(p[0]), float(p[1]))
            body.velocity = (float(v[0]), float(v[1]))
            shape = pymunk.Circle(body, float(r))
            shape.elasticity, shape.friction = self.e_particle, self.mu_particle
            space.add(body, shape)
            self.bodies.append(body)

        # Thick walls whose inner faces are the box edges (see WALL_HALF_THICKNESS).
        t, w, h = WALL_HALF_THICKNESS * d, scene.width, scene.height
        static = space.static_body
        for a, b in (
            ((-t, -t), (w + t, -t)),
            ((-t, h + t), (w + t, h + t)),
            ((-t, -t), (-t, h + t)),
            ((w + t, -t), (w + t, h + t)),
        ):
            seg = pymunk.Segment(static, a, b, t)
            seg.elasticity, seg.friction = self.e_wall, self.mu_wall
            space.add(seg)

        # The batch calls return bodies in the space's own order, static body
        # included: map that order to particle indices once.
        self._buf = batch.Buffer()
        self._order = _row_order(space, self.bodies, self._buf)
        rows = len(self._order)
        self._live = np.flatnonzero(self._order >= 0)  # rows holding particles
        if len(self._live) and self._live[-1] - self._live[0] + 1 == len(self._live):
            self._live = slice(int(self._live[0]), int(self._live[-1]) + 1)  # a view, not a copy, per step
        self._particle_rows = np.empty(scene.n, dtype=int)
        self._particle_rows[self._order[self._live]] = np.arange(len(self._order))[self._live]

        mass = np.ones(rows)
        mass[self._live] = scene.mass[self._order[self._live]]
        const = np.zeros((rows, 2))
        const[self._live] = constant_force(scene.forces, scene.n)[self._order[self._live]]
        self._mass_rows, self._const_rows = mass, const
        drag = scene.drag
        self._bed = None
        self._drag_terms = None
        # Per row: force = gain · (target − v). Without drag the force is constant.
        if isinstance(drag, BedDrag):
            # Re- and voidage-dependent: K and the target are recomputed every step.
            idx = self._order[self._live]
            self._bed = (drag.reordered(idx), mass[self._live], const[self._live].copy())
        elif drag is not None:
            k, u = drag.coefficients(scene.positions, scene.velocities)
            self._drag_terms = self._linear_drag(np.asarray(k, dtype=float), u)
        const[self._order < 0] = 0.0
        # Its own array: advance() writes each step's force into it, and set_drag reads _const_rows.
        self._force = np.array(const, order="C")
        self._force_buf = batch.Buffer()
        self._force_buf.set_float_buf(self._force.reshape(-1))
        self._lo = np.zeros(2)
        self._hi = np.array([w, h])
        self._read_state()
        self._origin = self._state[self._live, 0:2].copy()  # where the particles started, for "auto"
        # Seconds spent inside Chipmunk's own step: the rest of advance() is ours.
        self.library_seconds = 0.0

    def _use_spatial_index(self, space) -> None:
        """The spatial hash where ``spatial_hash`` asks for it (else the tree, Chipmunk's own)."""
        if self.spatial_hash > 0:
            # Chipmunk's default bounding-box tree re-balances as fast particles leave their
            # boxes: in a moving bed that dominates the step (see docs/performance.md).
            space.use_spatial_hash(self.spatial_hash * self.scene.diameter, 4 * self.scene.n)

    def _watch_motion(self, pos) -> None:
        """``"auto"``: switch the tree for the hash once the bed has moved (see
        :data:`MOVED_FRACTION`); called with the positions at each
        :data:`MOVE_CHECK_EVERY`-th engine step."""
        reach = (MOVED_DIAMETERS * self.scene.diameter) ** 2
        moved = np.count_nonzero(((pos - self._origin) ** 2).sum(axis=1) >= reach)
        if moved >= MOVED_FRACTION * self.scene.n:
            self.spatial_hash, self.hash_from_step = AUTO_CELL, self._engine_steps
            self._use_spatial_index(self.space)

    def _read_state(self) -> None:
        self._buf.clear()
        batch.get_space_bodies(self.space, _GET, self._buf)
        self._state = np.frombuffer(self._buf.float_buf()).reshape(len(self._order), 4).copy()

    def advance(self, steps: int) -> str | None:
        space, dt, buf, fbuf, force = self.space, self.dt, self._buf, self._force_buf, self._force
        drag_terms, lo, hi, live = self._drag_terms, self._lo, self._hi, self._live
        rows = len(self._order)
        tmp = np.empty_like(force)
        clock = time.perf_counter
        self.steps_taken = 0
        for taken in range(steps):
            buf.clear()
            batch.get_space_bodies(space, _GET, buf)
            state = np.frombuffer(buf.float_buf()).reshape(rows, 4)
            pos = state[live, 0:2]
            # One comparison catches NaN too: NaN fails both bounds.
            if not ((pos >= lo) & (pos <= hi)).all():
                self._state = state.copy()
                self.steps_taken = taken
                return self._why(pos)
            if self.auto and self.hash_from_step is None and self._engine_steps % MOVE_CHECK_EVERY == 0:
                self._watch_motion(pos)
            if drag_terms is not None:
                gain, v_inf = drag_terms
                np.subtract(v_inf, state[:, 2:4], out=tmp)
                np.multiply(gain, tmp, out=force)
            elif self._bed is not None:
                force[live] = self._bed_force(pos, state[live, 2:4])
            batch.set_space_bodies(space, _SET, fbuf)
            t0 = clock()
            space.step(dt)
            self.library_seconds += clock() - t0
            self._engine_steps += 1
        buf.clear()
        batch.get_space_bodies(space, _GET, buf)
        self._state = np.frombuffer(buf.float_buf()).reshape(rows, 4).copy()
        self.steps_taken = steps
        pos = self._state[live, 0:2]
        if not ((pos >= lo) & (pos <= hi)).all():
            return self._why(pos)
        return None

    def _linear_drag(self, k, u):
        """(gain, v_∞) per row for F = K (u − v), with the constant force folded in:
        v_∞ = u + F_const/K, gain = m (1 − e^(−K dt/m)) / dt, so that gain·(v_∞ − v)
        moves v exactly as the drag and the constant force would over one step."""
        rows, live, order = len(self._order), self._live, self._order
        coef = np.ones(rows)
        coef[live] = k[order[live]]
        target = np.zeros((rows, 2))
        target[live] = np.broadcast_to(u, (self.scene.n, 2))[order[live]]
        v_inf = target + self._const_rows / coef[:, None]
        decay = np.exp(-self.dt * coef / self._mass_rows)
        gain = (self._mass_rows * (1 - decay) / self.dt)[:, None]
        gain[order < 0] = 0.0
        return gain, v_inf

    def set_drag(self, coefficient, fluid_velocity) -> None:
        """Per particle K (N,) in kg/s and u (N, 2) in m/s: F = K (u − v) from now on."""
        self._bed = None
        self._drag_terms = self._linear_drag(
            np.asarray(coefficient, dtype=float), np.asarray(fluid_velocity, dtype=float)
        )

    def fuse(self, operation) -> bool:
        """The scene's own drag refresh runs every step inside :meth:`advance`."""
        return isinstance(operation, DragRefresh) and operation.drag is self.scene.drag and self._bed is not None

    def _bed_force(self, pos, vel):
        """The force that moves v exactly as F_const + K (u_t − v) would over dt."""
        law, mass, const = self._bed
        k, target = law.coefficients(pos, vel)
        v_new = exact_drag_velocity(vel, const, k, target, mass, self.dt)
        return mass[:, None] * (v_new - vel) / self.dt

    def _why(self, pos) -> str:
        bad = ~np.isfinite(pos).all(axis=1)
        if bad.any():
            return f"non-finite position of particle {int(self._order[self._live][int(np.argmax(bad))])}"
        out = ~((pos >= self._lo) & (pos <= self._hi)).all(axis=1)
        i = int(np.argmax(out))
        return f"particle {int(self._order[self._live][i])} left the box at ({pos[i, 0]:.4g}, {pos[i, 1]:.4g}) m"

    def positions(self) -> np.ndarray:
        return self._state[self._particle_rows, 0:2].copy()

    def velocities(self) -> np.ndarray:
        return self._state[self._particle_rows, 2:4].copy()

    def angular_velocities(self) -> np.ndarray:
        """Spin ω (N,), rad/s, counter-clockwise."""
        return np.array([b.angular_velocity for b in self.bodies])

    def state(self) -> dict:
        """The whole Chipmunk space as pymunk pickles it: bodies, shapes and the
        cached contacts with their accumulated impulses (Chipmunk's warm start), its
        timestamp and last step. Not all of Chipmunk's step is in it: the spatial
        index is rebuilt from the shapes (and the spatial hash, which the pickle
        forgets, set again), and measured, a restored bed's first step leaves the
        original's velocities by about 1e-4 m/s, with equal arbiters. So a resumed
        pymunk run agrees with an uninterrupted one in its statistics, not bit for
        bit. Also the drag set through :meth:`set_drag`, where one was."""
        out = {
            "space": np.frombuffer(pickle.dumps(self.space), dtype=np.uint8).copy(),
            "bed": np.array(self._bed is not None),
        }
        if self._drag_terms is not None:
            out["drag_gain"], out["drag_target"] = (np.array(a) for a in self._drag_terms)
        if self.auto:  # where the bed started, the steps taken, and whether the hash took over
            out["index_origin"], out["index_steps"] = self._origin.copy(), np.array(self._engine_steps)
            out["hash_from_step"] = np.array(-1 if self.hash_from_step is None else self.hash_from_step)
        return out

    def restore(self, state: dict) -> None:
        try:
            space = pickle.loads(np.asarray(state["space"], dtype=np.uint8).tobytes())
        except AssertionError as err:  # pymunk refuses a space pickled by another pymunk version
            raise ValueError(f"the checkpoint's Chipmunk space: {err}") from None
        bodies = list(space.bodies)
        buf = batch.Buffer()
        if len(bodies) != len(self.bodies) or not np.array_equal(_row_order(space, bodies, buf), self._order):
            raise ValueError("the checkpoint's Chipmunk space does not hold this scene's particles")
        if self.auto and "index_steps" in state:
            self._origin = np.array(state["index_origin"], dtype=float)
            self._engine_steps = int(state["index_steps"])
            switched = int(state["hash_from_step"])
            self.hash_from_step = None if switched < 0 else switched
            self.spatial_hash = 0.0 if switched < 0 else AUTO_CELL
        self._use_spatial_index(space)  # pymunk's pickle keeps the shapes, not the index they were in
        self.space, self.bodies, self._buf = space, bodies, buf
        if not bool(state["bed"]):
            self._bed = None  # set_drag had taken over from the bed law
        if "drag_gain" in state:
            self._drag_terms = (np.array(state["drag_gain"], dtype=float), np.array(state["drag_target"], dtype=float))
        self._read_state()

    def _index_note(self) -> str:
        if self.spatial_hash <= 0:
            return "bounding-box tree"  # also "auto" on a bed that never moved: as the tree alone had it
        if self.hash_from_step is not None:
            return f"bounding-box tree, then spatial hash, cell {self.spatial_hash:g} d from engine step {self.hash_from_step}"
        return f"spatial hash, cell {self.spatial_hash:g} d"

    def info(self) -> dict:
        return {
            "iterations": self.iterations,
            "collision_slop_m": self.slop * self.scene.diameter,
            "spatial_index": self._index_note(),
            "elasticity_particle": self.e_particle,
            "elasticity_wall": self.e_wall,
            "pymunk_version": pymunk.version,
            **(
                {"friction_particle": self.mu_particle, "friction_wall": self.mu_wall, "moment": "sphere 2/5 m R^2"}
                if self.scene.friction > 0
                else {}
            ),
        }


register("pymunk", PymunkEngine)
