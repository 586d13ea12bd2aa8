"""Compile the numba kernels the suite will need, on the second core, while the first
tests run on the first: ``python warm_kernels.py``. Started by conftest.py at the
session's start. numba keeps each compiled kernel in its on-disk cache, which every
test process then loads (a cold suite spends more than half its time compiling). The
kernels the first tests need at once come last; a test that gets to a kernel first
compiles it itself, as it would without this. After them it pours the experiment
scene's bed into the session's cache (conftest.py gives it that folder)."""

import os
import warnings

os.nice(10)  # the tests come first

from pymunkbed import build_scene, load_scenario, run  # noqa: E402

warnings.simplefilter("ignore")

QUIET = {"snapshot": False, "unsafe": True, "on_warning": lambda m: None}
SD = {"engine": "spring-dashpot"}
for overrides, kw in (
    (["contact.friction=0.5"], SD),  # friction: contact_forces_full, _advance_full
    (["contact.friction=0.5", "flow.drag=gidaspow"], SD),  # friction under a bed law
    (["flow.drag=gidaspow"], SD),  # a bed law in the kernel: _advance_bed
    ([], dict(SD, threads=2)),  # the parallel kernels
    (["flow.drag=gidaspow"], dict(SD, threads=2)),
    ([], SD),
):
    try:
        run(load_scenario(overrides=overrides), "liquid", 30.0, t_end=0.01, **QUIET, **kw)
    except Exception:  # a warm-up only: whatever fails here fails again, and is seen, in its test
        pass
try:
    run(load_scenario("mixture"), "liquid", 30.0, t_end=0.01, **QUIET, **SD)  # unequal pairs
    run(load_scenario("bubbling", overrides=["particles.count=300"]), t_end=0.001, **QUIET)  # the Darcy grid
except Exception:
    pass
try:  # last: the experiment's poured bed (about 11 s), for the tests that meet it after this
    build_scene(load_scenario("experiment"))
except Exception:
    pass
