"""Mission recordings within a disk budget: the oldest mission folders go first.

Each ``rover-fw run`` writes one folder (report, plots, the MCAP recording) under the
service's ``out/``; a 15-minute mission at 15 fps is several hundred MB. The service
prunes before every start (``ExecStartPre``), so the disk never fills across missions.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Entry:
    path: Path
    size: int  # bytes of the regular files in it (symlinks are not followed)
    newest: float  # mtime of the newest file in it: when the mission last wrote


def entries(folder: Path) -> list[Entry]:
    """The folder's top-level entries (mission folders, stray files), oldest first."""
    found = []
    for path in folder.iterdir() if folder.is_dir() else ():
        if path.is_dir() and not path.is_symlink():
            stats = [Path(base, f).lstat() for base, _, files in os.walk(path) for f in files]
        else:
            stats = [path.lstat()]
        newest = max((s.st_mtime for s in stats), default=path.lstat().st_mtime)
        found.append(Entry(path, sum(s.st_size for s in stats), newest))
    return sorted(found, key=lambda e: (e.newest, e.path.name))


def prune(folder: Path, budget_bytes: int, *, keep: int = 1, dry_run: bool = False) -> list[Entry]:
    """Delete the oldest entries until the rest fit in ``budget_bytes``; the newest
    ``keep`` always stay (the mission just recorded is the one worth looking at)."""
    listing = entries(folder)
    total = sum(e.size for e in listing)
    removed = []
    for entry in listing[: max(0, len(listing) - keep)]:
        if total <= budget_bytes:
            break
        if not dry_run:
            if entry.path.is_dir() and not entry.path.is_symlink():
                shutil.rmtree(entry.path)
            else:
                entry.path.unlink()
        total -= entry.size
        removed.append(entry)
    return removed
