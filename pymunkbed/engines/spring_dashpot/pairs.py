"""The walk over the pairs of neighbouring particles, written once: :func:`pair_walk`
makes it around a pair function. Every kernel's pairs go through it: the force loop
of equal, frictionless particles, the unequal-pair rule's, friction's, and the
overlap search.

Each particle i meets the particles after it in its own cell's list, then those
in the E, NW, N and NE cells, so every pair once. In the force loop of equal,
frictionless particles the five cells are written out, not looped over with their
offsets in tuples: the same pairs in the same order, and a step on one core took
20-27 % less time (10,000 particles, packed and lifting). The walk by rows loops
over the five, the pair's code in it once.

The pair function's body is written into the walk's text, not called: a call,
even one numba inlines, passes the arrays anew for each pair, and around
friction's pair (17 arguments) the walk stepped a packed bed of 10,000 at
2.3e6-4e6 particle-steps/s against 1.0e7-1.4e7 with the code in the loop
(one thread, a kernel call timed alone, best of 5).
"""

from __future__ import annotations

import ast
import copy
import inspect
import math
import textwrap

from numba import njit, prange

# The walk, around the pair's code PAIR, which sees i, j and the pair function's own
# arguments ARGS. A pair's result (1 where the two overlap, else 0) is added up
# where it is wanted: the force loop's walk adds up nothing, which saved a third of
# its time.
_WALK = '''
@njit(inline="always")
def passing(i, j, nxt, ARGS):
    """i's partners from j on down j's list."""
    while j >= 0:
        SILENT_PAIR
        j = nxt[j]


@njit(inline="always")
def column(cx, rows, nx, ny, head, nxt, ARGS):
    """The pairs whose first particle lies in column cx, bottom to top over its first
    rows cells (the rest are empty); writes reach columns cx - 1 ... cx + 1."""
    east = cx + 1 < nx
    west = cx > 0
    for cy in range(rows):
        c = cy * nx + cx
        up = cy + 1 < ny
        i = head[c]
        while i >= 0:
            passing(i, nxt[i], nxt, ARGS)
            if east:
                passing(i, head[c + 1], nxt, ARGS)
            if up:
                if west:
                    passing(i, head[c + nx - 1], nxt, ARGS)
                passing(i, head[c + nx], nxt, ARGS)
                if east:
                    passing(i, head[c + nx + 1], nxt, ARGS)
            i = nxt[i]


@njit(inline="always")
def columns(nx, ny, head, nxt, ARGS):
    rows = head[-1]
    blocks = (nx + 1) // 2
    for parity in range(2):
        for b in prange((blocks + 1 - parity) // 2):
            block = 2 * b + parity
            for cx in range(2 * block, min(2 * block + 2, nx)):
                column(cx, rows, nx, ny, head, nxt, ARGS)


@njit(inline="always")
def by_rows(rows, nx, ny, head, nxt, ARGS):
    found = 0
    for cy in range(rows):
        up = cy + 1 < ny
        for cx in range(nx):
            c = cy * nx + cx
            east = cx + 1 < nx
            west = cx > 0
            i = head[c]
            while i >= 0:
                # The pair's code once, in a loop over the five cells, not five times: a
                # friction pair is long, and five copies of it took numba 27 s to compile
                # against 12 s.
                for o in range(5):
                    if o == 0:
                        j = nxt[i]
                    elif o == 1:
                        j = head[c + 1] if east else -1
                    elif o == 2:
                        j = head[c + nx - 1] if up and west else -1
                    elif o == 3:
                        j = head[c + nx] if up else -1
                    else:
                        j = head[c + nx + 1] if up and east else -1
                    while j >= 0:
                        COUNTED_PAIR
                        j = nxt[j]
                i = nxt[i]
    return found
'''

# The names of the two loops the pair's code goes into (passing's and by_rows'),
# which it must not assign.
_WALK_NAMES = frozenset("i j nxt head c cx cy rows nx ny east west up o found".split())


def _pair_code(pair) -> tuple[str, str, list[str]]:
    """(the code that adds the result up into ``found``, the code that drops it, the
    arguments after i and j) of a pair function whose every ``return`` ends it: the
    last statement of its body, or the last of an ``if`` just before that."""
    fn = ast.parse(textwrap.dedent(inspect.getsource(pair))).body[0]
    params = [a.arg for a in fn.args.args]
    body = fn.body[1:] if isinstance(fn.body[0], ast.Expr) and isinstance(fn.body[0].value, ast.Constant) else fn.body
    tails = {id(body[-1])}
    if len(body) > 1 and isinstance(body[-2], ast.If) and not body[-2].orelse:
        tails.add(id(body[-2].body[-1]))
    for node in ast.walk(ast.Module(body=body, type_ignores=[])):
        if isinstance(node, ast.Return) and id(node) not in tails:
            raise TypeError(f"{pair.__name__}: a return before the end of the pair (its code goes into a loop)")
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store) and node.id in _WALK_NAMES:
            raise TypeError(f"{pair.__name__}: assigns {node.id!r}, one of the walk's own names")
    if not isinstance(body[-1], ast.Return) or params[:2] != ["i", "j"]:
        raise TypeError(f"{pair.__name__}: must be pair(i, j, ...) and end in a return")

    def code(counted: bool) -> str:
        class Result(ast.NodeTransformer):
            def visit_Return(self, node):
                if not counted:
                    return ast.Pass()
                return ast.AugAssign(target=ast.Name("found", ast.Store()), op=ast.Add(), value=node.value)

        tree = ast.fix_missing_locations(Result().visit(ast.Module(body=copy.deepcopy(body), type_ignores=[])))
        return ast.unparse(tree)

    return code(True), code(False), params[2:]


def pair_walk(pair):
    """``(columns, rows, column)``: the walk around ``pair(i, j, *args)``, a plain
    function that adds the pair's force and returns 1 where the two overlap (else
    0), its returns only at its end. Its code goes into the walk's loops (each walk
    takes the pair's arguments after its own), so it is written as numba compiles
    it, and its module's names are the walk's. ``columns(nx, ny, head, nxt, *args)``
    goes through the columns of cells in blocks of two, the blocks in two passes
    (``prange``: the blocks of a pass touch no particle in common, so they run in
    parallel, while every particle's sum keeps one order). ``rows(rows, nx, ny,
    head, nxt, *args)`` goes through the cells row by row from the floor, on one
    core, and returns how many pairs overlap. ``column`` is one column of
    ``columns``, for the benchmarks that time the passes. All are inlined into
    their kernels."""
    counted, silent, args = _pair_code(pair)

    def indented(code: str, line: str) -> str:
        pad = line[: len(line) - len(line.lstrip())]
        return textwrap.indent(code, pad).lstrip()

    text = _WALK
    for mark, code in (("COUNTED_PAIR", counted), ("SILENT_PAIR", silent)):
        line = next(x for x in text.splitlines() if x.strip() == mark)
        text = text.replace(mark, indented(code, line))
    scope = {**pair.__globals__, "njit": njit, "prange": prange}
    exec(compile(text.replace("ARGS", ", ".join(args)), f"<pair walk of {pair.__name__}>", "exec"), scope)
    return scope["columns"], scope["by_rows"], scope["column"]


def _pair_force(i, j, pos, vel, radius, k, gamma, f):
    """The pair (i, j) of equal, frictionless particles: its force into ``f``; 1 when
    the two overlap."""
    dx = pos[i, 0] - pos[j, 0]
    dy = pos[i, 1] - pos[j, 1]
    r2 = dx * dx + dy * dy
    reach = radius[i] + radius[j]
    if not (r2 >= reach * reach or r2 == 0.0):  # (a NaN distance goes on, as it always did)
        r = math.sqrt(r2)
        nx_ = dx / r
        ny_ = dy / r
        xi_dot = -((vel[i, 0] - vel[j, 0]) * nx_ + (vel[i, 1] - vel[j, 1]) * ny_)
        fn = k * (reach - r) + gamma * xi_dot
        # Equal and opposite: momentum is conserved pair by pair (Eq. 1).
        f[i, 0] += fn * nx_
        f[i, 1] += fn * ny_
        f[j, 0] -= fn * nx_
        f[j, 1] -= fn * ny_
        return 1
    return 0


_pair_forces_walk, _, _column_pairs_walk = pair_walk(_pair_force)


@njit(inline="always")
def _pair_forces(pos, vel, radius, k, gamma, nx, ny, head, nxt, f):
    """Add every pair's force into ``f``, from the cell list :func:`_link` built, column
    blocks in two passes (see :func:`pair_walk`)."""
    _pair_forces_walk(nx, ny, head, nxt, pos, vel, radius, k, gamma, f)


@njit(inline="always")
def _column_pairs(cx, rows, pos, vel, radius, k, gamma, nx, ny, head, nxt, f):
    """Column ``cx`` alone (the benchmarks time the passes with it)."""
    _column_pairs_walk(cx, rows, nx, ny, head, nxt, pos, vel, radius, k, gamma, f)
