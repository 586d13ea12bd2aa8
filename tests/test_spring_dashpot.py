"""The spring-dashpot engine against analytic physics and its numpy reference."""

import math

import numba
import numpy as np
import pytest

from pymunkbed import build_scene, contact, load_scenario, run
from pymunkbed.engines import make_engine
from pymunkbed.engines.spring_dashpot import (
    SpringDashpotEngine,
    cell_work,
    contact_forces,
    contact_forces_reference,
    overlapping_pairs,
)
from pymunkbed.validate import floor_bounce, one_particle, pair_bounce, place, stokes_rise_exact

INTEGRATORS = ("euler", "semi-implicit-euler", "velocity-verlet")
TWO_CORES = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="one core: numba has no second thread")
# Each integrator under Stokes drag, and a bed law: the runs the thread-count tests compare.
#: The other integrators' and the bed law's parallel kernels each take about 30 s to
#: compile on a fresh clone, a third of the suite's budget: they run under -m slow.
THREAD_CASES = [
    ("semi-implicit-euler", "stokes"),
    *(
        pytest.param(*case, marks=pytest.mark.slow)
        for case in (("velocity-verlet", "stokes"), ("euler", "stokes"), ("semi-implicit-euler", "gidaspow"))
    ),
]


def dt_for(scene, integrator):
    """t_c/50, except explicit Euler, which needs ω₀dt ~ 1e-3 to keep e within 2 %."""
    return scene.contact_duration() / (50 if integrator != "euler" else 2000)


def _wide_bed(drag):
    """The paper's bed, 3000 particles in a box 5 m wide, under ``drag``: packed under
    Stokes drag (v_f = 0), just moving under a bed law (v_f = 0.03 m/s)."""
    sc = load_scenario(overrides=["particles.count=3000", "box.width=5.0", f"flow.drag={drag}"])
    return build_scene(sc, "liquid", 0.0 if drag == "stokes" else 0.03)


def dense_state(n=400, width=0.15, height=0.12, seed=1):
    """Random overlapping discs, some across the walls, with random velocities."""
    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.004, 0.006, n)
    pos = np.column_stack([rng.uniform(0, width, n), rng.uniform(0, height, n)])
    vel = rng.normal(0, 0.5, (n, 2))
    return pos, vel, radius


def numba_forces(pos, vel, radius, k, gamma, width, height, capacity=0):
    reach = 2 * radius.max()
    nx, ny = max(1, int(width / reach)), max(1, int(height / reach))
    cell = max(width / nx, height / ny)
    nx, ny = math.ceil(width / cell), math.ceil(height / cell)
    f = np.zeros_like(pos)
    work = cell_work(nx, ny, len(radius))
    contact_forces(pos, vel, radius, k, gamma, width, height, cell, nx, ny, *work, f)
    pairs = np.zeros((capacity, 2), dtype=np.int64)
    count = overlapping_pairs(pos, radius, cell, nx, ny, *work, pairs)
    return f, pairs[:count], count


@pytest.mark.parametrize("width,height", [(0.15, 0.12), (0.6, 0.03), (0.011, 0.4)])
def test_numba_forces_equal_numpy_reference(width, height):
    pos, vel, radius = dense_state(width=width, height=height)
    mass = 2000 * math.pi * (2 * radius) ** 3 / 6
    ref = contact_forces_reference(pos, vel, radius, mass, 2000.0, 0.03, width, height)
    got, _, _ = numba_forces(pos, vel, radius, 2000.0, 0.03, width, height)
    assert np.abs(ref).max() > 0
    assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max()


@pytest.mark.parametrize("width,height", [(0.15, 0.12), (0.6, 0.03), (0.011, 0.4)])
def test_cell_list_finds_the_brute_force_pairs(width, height):
    pos, vel, radius = dense_state(width=width, height=height)
    _, pairs, count = numba_forces(pos, vel, radius, 2000.0, 0.0, width, height, capacity=20000)
    assert 0 < count <= 20000
    found = {(min(a, b), max(a, b)) for a, b in pairs}
    assert len(found) == count  # no pair visited twice
    i, j = np.triu_indices(len(radius), 1)
    overlap = np.linalg.norm(pos[i] - pos[j], axis=1) < radius[i] + radius[j]
    assert found == set(zip(i[overlap].tolist(), j[overlap].tolist()))


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_floor_bounce_restitution(integrator):
    base = one_particle(gravity=False)
    r = float(base.radius[0])
    scene = place(base, [[0.075, r + 1e-4]], [[0.0, -1.0]])
    e = floor_bounce(SpringDashpotEngine(scene, dt_for(scene, integrator), integrator), r)
    assert e == pytest.approx(contact.restitution(scene.stiffness, scene.damping, float(scene.mass[0])), rel=0.02)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_pair_restitution_and_momentum(integrator):
    base = build_scene(load_scenario(overrides=["particles.count=2", "gravity.acceleration=0"]), "none")
    r = float(base.radius[0])
    scene = place(base, [[0.07 - r, 0.2], [0.08 + r, 0.2]], [[1.0, 0.0], [-0.5, 0.0]])
    e, dp = pair_bounce(SpringDashpotEngine(scene, dt_for(scene, integrator), integrator), r, scene.mass)
    assert e == pytest.approx(0.9, rel=0.02)  # the scenario's pair restitution
    assert dp <= 1e-12


def test_explicit_euler_gains_energy_at_the_papers_step():
    # ω₀dt ≈ 1.4 at dt = 1e-3: |1 + iω₀dt| > 1 each step, far more than the dashpot takes.
    base = one_particle(gravity=False)
    r = float(base.radius[0])
    scene = place(base, [[0.075, r + 1e-4]], [[0.0, -1.0]])
    assert floor_bounce(SpringDashpotEngine(scene, 1e-3, "euler"), r) > 1.0
    assert floor_bounce(SpringDashpotEngine(scene, 1e-3, "semi-implicit-euler"), r) < 1.0


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_resting_overlap_is_net_weight_over_stiffness(integrator):
    base = one_particle("liquid", 0.0)
    r = float(base.radius[0])
    scene = place(base, [[0.075, r]], [[0.0, 0.0]])
    # Explicit Euler settles only where its gain per step is below the dashpot's
    # loss (ω₀dt < 2ζ), hence its smaller step.
    eng = SpringDashpotEngine(scene, dt_for(scene, integrator), integrator)
    assert eng.advance(int(0.3 / eng.dt)) is None
    g_eff = scene.gravity * (1 - scene.fluid.density / scene.particle_density)
    expected = float(scene.mass[0]) * g_eff / scene.stiffness
    assert r - eng.positions()[0, 1] == pytest.approx(expected, rel=0.02)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_stokes_rise(integrator):
    v_f, dt = 60.0, 1e-4
    base = one_particle("liquid", v_f)
    r = float(base.radius[0])
    scene = place(base, [[0.075, r]], [[0.0, 0.0]])
    eng = SpringDashpotEngine(scene, dt, integrator)
    t, y = [0.0], [r]
    for _ in range(100):
        assert eng.advance(100) is None
        t.append(t[-1] + 100 * dt)
        y.append(eng.positions()[0, 1])
    exact = stokes_rise_exact(np.array(t), r, v_f, scene.terminal_velocity(), scene.relaxation_time())
    assert scene.terminal_velocity() == pytest.approx(54.41, abs=0.01)
    assert np.abs(np.array(y) - exact).max() <= 1e-3 * (exact[-1] - r)


def test_velocity_verlet_free_fall_is_exact():
    # Constant acceleration: velocity Verlet is exact to rounding, Euler is not.
    base = one_particle()
    scene = place(base, [[0.075, 0.3]], [[0.0, 0.0]])
    eng = SpringDashpotEngine(scene, 1e-3, "velocity-verlet")
    assert eng.advance(200) is None
    t = 0.2
    assert eng.positions()[0, 1] == pytest.approx(0.3 - 0.5 * scene.gravity * t * t, abs=1e-12)
    assert eng.velocities()[0, 1] == pytest.approx(-scene.gravity * t, abs=1e-12)


def test_exact_drag_is_stable_for_tiny_particles():
    # d = 1e-4 m in water: τ_p ≈ 1.1 ms ≈ dt. Explicit drag would still be stable
    # here (dt < 2τ_p), so take dt = 5τ_p: the particle must settle at v_t.
    sc = load_scenario(overrides=["particles.count=1", "particles.diameter=1e-4"])
    scene = build_scene(sc, "liquid", 0.0)
    scene = place(scene, [[0.075, 0.3]], [[0.0, 0.0]])
    tau = scene.relaxation_time()
    eng = SpringDashpotEngine(scene, 5 * tau, "semi-implicit-euler")
    assert eng.advance(20) is None
    assert eng.velocities()[0, 1] == pytest.approx(-scene.terminal_velocity(), rel=1e-9)


def test_same_scene_gives_identical_trajectory():
    scene = build_scene(load_scenario(overrides=["particles.packing=random"]), "liquid", 50.0)
    dt = scene.contact_duration() / 50
    a, b = SpringDashpotEngine(scene, dt), SpringDashpotEngine(scene, dt)
    assert a.advance(3000) is None and b.advance(3000) is None
    assert np.array_equal(a.positions(), b.positions())
    assert np.array_equal(a.velocities(), b.velocities())
    assert not np.array_equal(a.positions(), scene.positions)


def test_advance_reports_escape_and_nan_at_once():
    base = one_particle(gravity=False)
    scene = place(base, [[0.075, 0.39]], [[0.0, 50.0]])  # 0.05 m per step: through the roof
    eng = SpringDashpotEngine(scene, 1e-3)
    reason = eng.advance(100)
    assert reason is not None and "left the box" in reason
    assert eng.positions()[0, 1] > scene.height  # stopped at the step it happened
    nan = SpringDashpotEngine(place(base, [[0.075, 0.2]], [[math.nan, 0.0]]), 1e-3)
    assert "non-finite" in nan.advance(10)
    assert SpringDashpotEngine(base, 1e-3).advance(0) is None


def test_info_and_run_through_runner(tmp_path):
    sc = load_scenario(overrides=["run.t_end=0.05", "run.sample_interval=0.01"])
    res = run(sc, "liquid", 0.0, engine="spring-dashpot", integrator="velocity-verlet")
    assert res.ok
    info = res.summary["engine_info"]
    assert info["integrator"] == "velocity-verlet"
    # Auto dt: the largest dt ≤ t_c/50 that divides t_end, so the run ends on t_end.
    assert 50.0 <= info["steps_per_contact"] < 50.0 * (1 + res.summary["dt"] / res.summary["t_end"]) + 1e-9
    assert info["contact_duration"] == pytest.approx(res.scene.contact_duration())
    t_end = res.summary["t_end"]
    assert res.summary["dt"] == pytest.approx(t_end / math.ceil(t_end / (res.scene.contact_duration() / 50)))
    assert res.summary["t_reached"] == pytest.approx(t_end)
    with pytest.raises(ValueError):
        make_engine("spring-dashpot", res.scene, 1e-4, integrator="rk4")


@pytest.mark.parametrize("integrator, drag", THREAD_CASES)
@TWO_CORES
def test_results_do_not_depend_on_the_thread_count(integrator, drag):
    # Each particle sums its own contacts in a fixed order: 1 and 2 threads agree bit for bit.
    scene = _wide_bed(drag)
    dt = dt_for(scene, integrator)
    out = []
    for threads in (1, 2):
        eng = make_engine("spring-dashpot", scene, dt, integrator=integrator, threads=threads)
        assert eng.info()["threads"] == threads
        assert eng.advance(300) is None
        out.append((eng.positions(), eng.velocities()))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])


def _cell_lists(head, nxt, ncells):
    out = []
    for c in range(ncells):
        listed, i = [], head[c]
        while i >= 0:
            listed.append(i)
            i = nxt[i]
        out.append(listed)
    return out


@pytest.mark.parametrize("reordered", [False, True])
def test_each_cell_list_runs_in_the_particles_order(reordered):
    # The order of every force sum is the cell lists' order: from each cell's highest
    # particle number down, whatever rows hold the particles (``reordered``: here in a
    # random order), and again on a second build into the same arrays.
    from pymunkbed.engines.spring_dashpot.cells import _link

    rng = np.random.default_rng(5)
    nx, ny, n = 7, 5, 400  # about 11 particles a cell
    head, nxt, _, _, _ = cell_work(nx, ny, n)
    number = rng.permutation(n) if reordered else np.arange(n)
    for top in (ny, 3):  # the second build fills fewer rows than the first
        cells = rng.integers(0, nx * top, n)
        assert _link(nx, head, nxt, cells, number, reordered) == top
        for c, listed in enumerate(_cell_lists(head, nxt, nx * ny)):
            assert sorted(listed) == np.flatnonzero(cells == c).tolist()
            assert np.all(np.diff(number[listed]) < 0)


@pytest.mark.parametrize("parallel", [False, True])
def test_the_link_in_shares_builds_the_one_cores_lists(parallel):
    # On several threads each links the rows of its own share that lie in its own
    # columns; the rest are linked after, on one core. Here the shares' columns are
    # set for the rows as they were, and then a third of the rows move anywhere: the
    # lists, the walls' force and the rows of cells must be those of the serial build.
    from pymunkbed.engines.spring_dashpot.cells import _cell_of, _cells_in_shares, _link, share_work
    from pymunkbed.engines.spring_dashpot.walls import _wall_force

    @numba.njit(parallel=parallel)
    def in_shares(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, number, f, shares):
        _cells_in_shares(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, number, f, shares)

    @numba.njit
    def serial(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, number, f):
        for i in range(pos.shape[0]):
            _wall_force(i, pos, vel, radius, k, gamma, width, height, f)
            cells[i] = _cell_of(i, pos, cell, nx, ny)
        return _link(nx, head, nxt, cells, number, True)

    rng = np.random.default_rng(7)
    n, width, height, cell = 600, 0.2, 0.1, 0.01
    nx, ny = 20, 10
    pos = np.column_stack([rng.uniform(-0.01, width + 0.01, n), rng.uniform(0, 0.06, n)])
    pos = pos[np.lexsort((pos[:, 1] // cell, np.clip(pos[:, 0] // cell, 0, nx - 1)))]  # sorted by cell
    vel, radius = rng.normal(0, 0.1, (n, 2)), np.full(n, 0.004)
    number = rng.permutation(n)
    work, ref_work = cell_work(nx, ny, n), cell_work(nx, ny, n)
    for shares_count in (1, 2, 3):
        shares = share_work(n, shares_count, nx)
        bounds = shares[0]
        col = np.clip(pos[:, 0] // cell, 0, nx - 1).astype(int)
        bounds[1] = [0, *col[[n * t // shares_count for t in range(1, shares_count)]], nx]
        bounds[0] = np.searchsorted(col, bounds[1])
        moved = pos.copy()
        some = rng.random(n) < 1 / 3
        moved[some] = np.column_stack([rng.uniform(0, width, some.sum()), rng.uniform(0, height, some.sum())])
        f, ref_f = np.zeros((n, 2)), np.zeros((n, 2))
        in_shares(
            moved, vel, radius, 1e3, 1.0, width, height, cell, nx, ny, work[0], work[1], work[2], number, f, shares
        )
        rows = serial(moved, vel, radius, 1e3, 1.0, width, height, cell, nx, ny, *ref_work[:3], number, ref_f)
        assert (bounds[2, :shares_count].sum() > 0) == (shares_count > 1)  # rows crossed into others' columns
        assert work[0][-1] == rows
        assert _cell_lists(work[0], work[1], nx * ny) == _cell_lists(ref_work[0], ref_work[1], nx * ny)
        assert np.array_equal(work[2], ref_work[2]) and np.array_equal(f, ref_f)


@TWO_CORES
def test_rows_outside_their_shares_columns_change_no_result(monkeypatch):
    # Without re-sorting, and with the seam between the shares' columns moved away from
    # the one between their rows, many rows lie outside their share's columns at every
    # step: the crossed rows' serial link must keep every list, and so the run, that of
    # one core. The bed is the jittered, pressed and moving lattice below, every
    # particle in contact (the lifting bench bed has none).
    from pymunkbed.engines import spring_dashpot

    monkeypatch.setattr(spring_dashpot, "SORT_EVERY", 10**9)
    scene = _pressed_lattice()
    dt = scene.contact_duration() / 50
    one, two = (make_engine("spring-dashpot", scene, dt, threads=t) for t in (1, 2))
    assert one.advance(1) is None and two.advance(1) is None  # sorted, its shares set
    two._shares[0][1, 1] += 40  # 40 columns of cells of share 1's rows now belong to share 0
    crossed = 0
    for _ in range(10):
        assert one.advance(100) is None and two.advance(100) is None
        crossed = max(crossed, int(two._shares[0][2].sum()))
    assert crossed > 100
    assert _same_run(one, two)


def _pressed_lattice():
    """3000 discs on a jittered square lattice of spacing 1.6 R, each pressed into its
    neighbours, moving at random (0.5 m/s), in the liquid at 60 m/s."""
    base = build_scene(load_scenario(overrides=["particles.count=3000", "box.width=5.0"]), "liquid", 60.0)
    r = float(base.radius[0])
    rng = np.random.default_rng(7)
    per_row = int((base.width - 2 * r) / (1.6 * r))
    k = np.arange(base.n)
    pos = np.column_stack([r + 1.6 * r * (k % per_row), r + 1.6 * r * (k // per_row)])
    pos += rng.uniform(-0.1 * r, 0.1 * r, pos.shape)
    pos[:, 1] = np.maximum(pos[:, 1], r)
    return place(base, pos, rng.normal(0.0, 0.5, pos.shape))


def _same_run(a, b):
    return all(
        np.array_equal(x, y)
        for x, y in (
            (a.positions(), b.positions()),
            (a.velocities(), b.velocities()),
            (a.contact_forces(), b.contact_forces()),
        )
    )


@TWO_CORES
def test_rows_sorted_by_cell_change_no_result():
    # On 2 threads the engine stores the particles column of cells by column, sorted
    # again every SORT_EVERY steps, while each cell's list keeps the particles' own
    # order: the run is bit for bit the 1-thread one, and a checkpoint, contact_forces()
    # or rows in any order (here shuffled) change nothing. Velocity Verlet carries the
    # contact force from step to step, so a force summed in another order would show.
    from pymunkbed.engines.spring_dashpot import SORT_EVERY

    # Cells of one to three particles, each pressed into its neighbours, so that a sum
    # in another order would differ in its last bits; and moving: rows change cells
    # between sorts.
    scene = _pressed_lattice()
    dt = scene.contact_duration() / 50
    one, two = (make_engine("spring-dashpot", scene, dt, integrator="velocity-verlet", threads=t) for t in (1, 2))
    steps = 2 * SORT_EVERY - 1  # sorted twice, and moving since
    assert one.advance(steps) is None and two.advance(steps) is None
    assert not np.array_equal(two._particle, np.arange(scene.n))  # it did sort
    assert _same_run(one, two)  # contact_forces() too, which puts the rows back in order
    resumed = make_engine("spring-dashpot", scene, dt, integrator="velocity-verlet", threads=2)
    resumed.restore(two.state())
    shuffled = make_engine("spring-dashpot", scene, dt, integrator="velocity-verlet", threads=2)
    shuffled.restore(two.state())
    shuffled._reorder(np.random.default_rng(3).permutation(scene.n))  # every cell's list out of row order
    shuffled._sorted, shuffled._since_sort = True, 0  # kept so for the next steps
    for eng in (one, two, resumed, shuffled):
        assert eng.advance(300) is None
    for eng in (two, resumed, shuffled):
        assert _same_run(one, eng)


@pytest.mark.parametrize("integrator, drag", THREAD_CASES)
@TWO_CORES
def test_the_escape_names_the_same_particle_on_any_thread_count(integrator, drag):
    # On several threads the run stops after the same step, in the same state, as on
    # one core: under each integrator, and under a bed law, whose drag is refreshed
    # between steps.
    scene = _wide_bed(drag)
    dt = dt_for(scene, integrator)
    reasons, ends = [], []
    for threads in (1, 2):
        eng = make_engine("spring-dashpot", scene, dt, integrator=integrator, threads=threads)
        assert eng.advance(100) is None
        state = eng.state()
        if drag == "stokes":
            state["velocities"][[2000, 2001]] = [[0.0, 5e3], [0.0, 4e3]]  # both leave through the roof
        else:  # a bed law's drag would stop them: put them out at once
            state["positions"][[2000, 2001], 1] = scene.height * 1.5
        eng.restore(state)
        reasons.append(eng.advance(100))
        ends.append((eng.steps_taken, eng.positions(), eng.velocities()))
    assert reasons[0] is not None and reasons[0].startswith("particle 2000 left the box")
    assert reasons[0] == reasons[1]
    assert (1 < ends[0][0] < 100 if drag == "stokes" else ends[0][0] == 1) and ends[0][0] == ends[1][0]
    assert np.array_equal(ends[0][1], ends[1][1]) and np.array_equal(ends[0][2], ends[1][2])


def test_the_engines_own_overlap_search_finds_the_brute_force_pairs():
    """What the timeseries' max_overlap reads on this engine, on one thread and with the
    rows sorted by cell on two."""
    sc = load_scenario(overrides=["particles.count=1000", "box.width=1.7"])
    scene = build_scene(sc, "liquid", 0.0)
    for threads in (1, 2):
        eng = make_engine("spring-dashpot", scene, dt=scene.contact_duration() / 50, threads=threads)
        assert eng.advance(400) is None  # settled into contact (and sorted, on two threads)
        a, b = eng.overlapping_pairs()
        pos, r = eng.positions(), scene.radius
        i, j = np.triu_indices(scene.n, 1)
        hit = np.linalg.norm(pos[i] - pos[j], axis=1) < r[i] + r[j]
        assert set(zip(a.tolist(), b.tolist())) == set(zip(i[hit].tolist(), j[hit].tolist()))
        assert len(a) > scene.n  # a packed bed: more contacts than discs
