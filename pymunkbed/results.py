"""Results on disk: one JSON encoding and one atomic writer for every file we write.

JSON has no NaN or infinity: a non-finite float is written as null (a value
that was not measured, or a run that failed), never as the invalid ``NaN``.
"""

from __future__ import annotations

import errno
import json
import math
import os
import threading
from contextlib import contextmanager
from pathlib import Path

import numpy as np


def jsonable(x):
    """``x`` with numpy scalars and arrays made plain and non-finite floats None."""
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def json_default(x):
    """numpy scalars in results, as JSON numbers (``json.dumps(..., default=json_default)``)."""
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.bool_):
        return bool(x)
    raise TypeError(type(x))


def dumps(obj) -> str:
    """Indented JSON with a final newline; a non-finite float is null (:func:`jsonable`),
    never the invalid ``Infinity`` or ``NaN``."""
    return json.dumps(jsonable(obj), indent=2, default=json_default, allow_nan=False) + "\n"


#: errno values of a disk that has no room left: full, over quota, a file past its size limit.
NO_ROOM = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})


@contextmanager
def naming(path: str | Path):
    """An OSError raised inside that names no file (a write() that meets a full disk
    names none) is raised again naming ``path``, so the one-line error says which."""
    try:
        yield
    except OSError as err:
        if err.filename is not None:
            raise
        raise OSError(err.errno, err.strerror or str(err), str(path)) from err


def temporary(path: str | Path) -> Path:
    """The temporary name beside ``path`` that this process and thread write it under,
    ``NAME.PID.THREAD.tmp.SUFFIX``: two writers of one file (two sweeps in one folder)
    each rename their own whole file into place, the last one wins; the suffix is
    kept, so that a figure's format is read from it."""
    path = Path(path)
    return path.with_name(f"{path.name}.{os.getpid()}.{threading.get_ident()}.tmp{path.suffix}")


def is_temporary(name: str) -> bool:
    """Whether ``name`` is a :func:`temporary` one."""
    return ".tmp" in Path(name).suffixes


@contextmanager
def replacing(path: str | Path):
    """A :func:`temporary` path to write ``path``'s new content to: renamed onto
    ``path`` when the block ends, removed if it raises, so that a reader (or a run
    killed half-way) sees the old file or the new one, never a part of it. An
    OSError inside names ``path`` (:func:`naming`)."""
    path = Path(path)
    tmp = temporary(path)
    try:
        with naming(path):
            yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)  # the old file stays, whole; no part of the new one
        raise
    os.replace(tmp, path)


def half_written(folder: Path, name: str) -> list[Path]:
    """The :func:`temporary` files of ``name`` in ``folder`` whose writer is gone (a
    killed run's); not those another process on this host is writing now."""
    found = []
    for left in Path(folder).glob(f"{name}.*.tmp{Path(name).suffix}"):
        pid = left.name[len(name) + 1 :].split(".")[0]
        if not (pid.isdigit() and process_alive(int(pid))):
            found.append(left)
    return found


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` whole or not at all (:func:`replacing`)."""
    with replacing(path) as tmp:
        if isinstance(data, str):
            tmp.write_text(data)
        else:
            tmp.write_bytes(data)
    return Path(path)


def write_json(path: str | Path, obj) -> Path:
    """``obj`` as JSON at ``path``, atomically."""
    return write_atomic(path, dumps(obj))
