"""Claims on a sweep's points, so that sweeps sharing a folder (two at once on one
machine, or one on each of two hosts on a shared filesystem) compute each point
once. A point is run by the sweep that made its claim file, created with O_EXCL
(one creator wins, on any filesystem that honours it); the others wait for its
point.json and read it. A claim holds its owner's host and pid, and the owner
refreshes its time stamp while the point runs. A claim is taken over when its
owner is gone: on the same host, no such process; from another host, no refresh
for :data:`STALE_S` seconds.
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

from ..results import process_alive

CLAIM = "claim.json"
#: Seconds without a refresh after which another host's claim is taken over.
STALE_S = 120.0
#: Seconds between an owner's refreshes of its claims (well under STALE_S).
REFRESH_S = 10.0


def _mine() -> dict:
    return {"host": socket.gethostname(), "pid": os.getpid()}


def take(folder: Path) -> bool:
    """Claim the point in ``folder`` (made if need be): True if this process now
    owns it, False while another live sweep does."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / CLAIM
    for _ in range(2):  # once more after taking over a stale claim
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
        except FileExistsError:
            if _owner(path) == _mine():
                return True  # this process's own, left by a sweep of it that stopped (a notebook's)
            if not _take_over(path):
                return False
            continue
        with os.fdopen(fd, "w") as f:
            json.dump({**_mine(), "since": time.time()}, f)
        return True
    return False


def release(folder: Path) -> None:
    """Give up this process's claim on ``folder``'s point (done, or stopped)."""
    path = folder / CLAIM
    if _owner(path) == _mine():
        path.unlink(missing_ok=True)


def refresh(folders) -> None:
    """Tell the other hosts that this process's points in ``folders`` still run."""
    now = time.time()
    for folder in folders:
        try:
            os.utime(Path(folder) / CLAIM, (now, now))
        except OSError:
            pass  # released meanwhile, or taken over after all: nothing to refresh


def _owner(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text())
        return {"host": data["host"], "pid": data["pid"]}
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _gone(path: Path, owner: dict | None) -> bool:
    """Whether the claim at ``path`` has no live owner."""
    if owner is None:  # unreadable: half written, or not a claim; stale once it is old
        return _age(path) > STALE_S
    if owner["host"] != socket.gethostname():
        return _age(path) > STALE_S
    return not process_alive(owner["pid"])


def _age(path: Path) -> float:
    try:
        return time.time() - path.stat().st_mtime
    except OSError:
        return 0.0


def _take_over(path: Path) -> bool:
    """Remove a claim whose owner is gone; True if it is gone now. The claim is first
    renamed (only one taker can), then checked to be the one found stale: a fresh
    claim renamed in a race is put back."""
    owner = _owner(path)
    if not _gone(path, owner):
        return False
    aside = path.with_name(f"{CLAIM}.{os.getpid()}.stale")
    try:
        os.rename(path, aside)
    except FileNotFoundError:
        return True  # another taker removed it first: try to create ours
    if _owner(aside) != owner:  # renamed a claim made since: give it back
        try:
            os.link(aside, path)
        except OSError:
            pass
        aside.unlink(missing_ok=True)
        return False
    aside.unlink(missing_ok=True)
    return True
