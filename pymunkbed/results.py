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


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename, so a
    reader (or a run killed half-way) sees the old file or the new one, never a
    part of it."""
    path = Path(path)
    # A name of this process's and thread's own: two writers of one file (two sweeps
    # in one folder) each rename their own whole file into place, the last one wins.
    tmp = path.with_name(f"{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        with naming(path):
            if isinstance(data, str):
                tmp.write_text(data)
            else:
                tmp.write_bytes(data)
    except OSError:
        tmp.unlink(missing_ok=True)  # the old file stays, whole; no part of the new one
        raise
    os.replace(tmp, path)
    return path


def write_json(path: str | Path, obj) -> Path:
    """``obj`` as JSON at ``path``, atomically."""
    return write_atomic(path, dumps(obj))
