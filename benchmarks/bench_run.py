"""The paper's run on pymunkbed against a bare pymunk loop doing the same physics.

    python benchmarks/bench_run.py [--steps 100000] [--repeat 3]

Both loops step the 90-particle liquid bed (Table 1, dt = 1e-3 s) with batch
calls: read velocities, compute gravity − buoyancy + Stokes drag in numpy,
write forces, step. pymunkbed's loop also checks every step for non-finite or
escaped particles, and samples every 0.1 s (outside its timed stepping loop).
The two are run alternately, in the same process, and the medians compared.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
import pymunk
import pymunk.batch as batch

from pymunkbed import build_scene, load_scenario, run
from pymunkbed.contact import chipmunk_elasticities


def bare_loop(scene, dt: float, steps: int) -> float:
    """Seconds for ``steps`` steps of a hand-written pymunk loop, same scene."""
    space = pymunk.Space()
    space.collision_slop = 1e-3 * scene.diameter
    e_p, e_w = chipmunk_elasticities(scene.restitution_pair(), scene.restitution_wall())
    for r, m, p in zip(scene.radius, scene.mass, scene.positions):
        b = pymunk.Body(float(m), pymunk.moment_for_circle(float(m), 0, float(r)))
        b.position = tuple(p)
        c = pymunk.Circle(b, float(r))
        c.elasticity, c.friction = e_p, 0.0
        space.add(b, c)
    t, w, h = scene.diameter, scene.width, scene.height
    for a, b in (
        ((-t, -t), (w + t, -t)),
        ((-t, h + t), (w + t, h + t)),
        ((-t, -t), (-t, h + t)),
        ((w + t, -t), (w + t, h + t)),
    ):
        s = pymunk.Segment(space.static_body, a, b, t)
        s.elasticity, s.friction = e_w, 0.0
        space.add(s)
    fl = scene.fluid
    rows = len(space.bodies) + 1  # the static body is in the batch too
    m = np.append(scene.mass, 0.0)[:, None]
    c = np.append(6 * math.pi * fl.viscosity * scene.radius, 0.0)[:, None]
    weight = np.zeros((rows, 2))
    weight[:, 1] = -(m[:, 0] - fl.density * m[:, 0] / scene.particle_density) * scene.gravity
    u = np.array([0.0, scene.fluid_velocity])
    force = np.zeros((rows, 2))
    fbuf, vbuf = batch.Buffer(), batch.Buffer()
    fbuf.set_float_buf(force.reshape(-1))
    t0 = time.perf_counter()
    for _ in range(steps):
        vbuf.clear()
        batch.get_space_bodies(space, batch.BodyFields.VELOCITY, vbuf)
        v = np.frombuffer(vbuf.float_buf()).reshape(rows, 2)
        np.subtract(weight, c * (v - u), out=force)
        batch.set_space_bodies(space, batch.BodyFields.FORCE, fbuf)
        space.step(dt)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--velocity", type=float, default=30.0, help="liquid velocity, m/s (bed at rest below 54.41)")
    args = ap.parse_args()
    sc = load_scenario()
    dt = sc.dt
    t_end = args.steps * dt
    scene = build_scene(sc, "liquid", args.velocity)
    bare, ours, total = [], [], []
    for _ in range(args.repeat):
        bare.append(bare_loop(scene, dt, args.steps))
        t0 = time.perf_counter()
        res = run(sc, "liquid", args.velocity, t_end=t_end)
        total.append(time.perf_counter() - t0)
        ours.append(res.summary["wall_time_s"])
    b, o, tot = statistics.median(bare), statistics.median(ours), statistics.median(total)
    print(
        f"paper bed, 90 particles, liquid v_f={args.velocity:g} m/s, {args.steps} steps of {dt:g} s, median of {args.repeat}"
    )
    print(f"  bare pymunk batch loop      {b:8.2f} s  ({b / args.steps * 1e6:.1f} us/step)")
    print(f"  pymunkbed stepping loop     {o:8.2f} s  ({o / args.steps * 1e6:.1f} us/step)  ratio {o / b:.3f}")
    print(f"  pymunkbed whole run()       {tot:8.2f} s  (with sampling and setup)   ratio {tot / b:.3f}")


if __name__ == "__main__":
    main()
