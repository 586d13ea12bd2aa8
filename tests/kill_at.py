"""``python kill_at.py WHEN AT -- ARGS``: ``pymunkbed ARGS``, SIGKILLed from inside
at a chosen point, so a kill test is the same on every run and every machine.

WHEN is ``time``: the engine stops after AT s of bed time (rounded to its own
steps), in the middle of whatever it was asked to advance, and the process (its
whole process group, for a sweep's workers) is killed there. Or ``write``: the
AT-th checkpoint write is killed half-way through its bytes, as a full disk or a
power cut would leave it; AT written ``N:F`` kills the N-th write after the
fraction F of its bytes. Only engines driven by a :class:`Simulation` count.
"""

import os
import signal
import sys

from pymunkbed import checkpoint, results
from pymunkbed.cli import main
from pymunkbed.simulation import Simulation


def _die() -> None:
    # The whole group only where it is a session of its own (the tests start it with
    # start_new_session): never the group of whatever started it.
    if os.getpgid(0) == os.getsid(0):
        os.killpg(os.getpgid(0), signal.SIGKILL)
    os.kill(os.getpid(), signal.SIGKILL)


def kill_at_time(seconds: float) -> None:
    build = Simulation.__init__

    def init(self, scene, engine, **kw):
        build(self, scene, engine, **kw)
        advance, at = engine.advance, round(seconds / engine.dt)
        taken = [0]

        def advance_then_die(steps):
            if taken[0] <= at < taken[0] + steps:
                advance(at - taken[0])
                _die()
            taken[0] += steps
            return advance(steps)

        engine.advance = advance_then_die

    Simulation.__init__ = init


def kill_in_write(nth: int, fraction: float = 0.5) -> None:
    writes = [0]

    def half_then_die(path, data):
        writes[0] += 1
        if writes[0] < nth:
            return results.write_atomic(path, data)
        tmp = results.temporary(path)  # as write_atomic names it
        with open(tmp, "wb") as f:
            f.write(data[: int(len(data) * fraction)])
        _die()

    checkpoint.write_atomic = half_then_die


if __name__ == "__main__":
    when, at, sep, *args = sys.argv[1:]
    assert sep == "--", "usage: kill_at.py time|write AT -- ARGS"
    nth, _, fraction = at.partition(":")
    {
        "time": lambda: kill_at_time(float(at)),
        "write": lambda: kill_in_write(int(nth), float(fraction or 0.5)),
    }[when]()
    main(args, prog_name="pymunkbed")
