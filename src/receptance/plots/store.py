"""Figure files kept by the digest of what they were drawn from, across results folders.

``receptance run`` names each figure by a digest of its whole input (the code, the case,
the study, every number shown; :func:`receptance.pipeline.draw_study`). A figure drawn once
is kept here under that digest; a later run that needs the same figure, into any folder,
copies the file instead of drawing it (a copy, never a link: a file edited or redrawn in a
results folder leaves the store as it was). The store keeps the most recently used files
up to :func:`limit_bytes`.

``$RECEPTANCE_FIGURE_CACHE``: the folder (default ``<user cache>/receptance/figures``);
``off`` (or ``0``, empty) keeps nothing. ``$RECEPTANCE_FIGURE_CACHE_MB``: the size limit
(default 256).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

__all__ = ["fetch", "keep", "limit_bytes", "prune", "store_dir"]

_OFF = ("", "0", "off", "no", "false")


def store_dir() -> Path | None:
    """The store's folder; ``None`` when ``$RECEPTANCE_FIGURE_CACHE`` turns it off."""
    env = os.environ.get("RECEPTANCE_FIGURE_CACHE")
    if env is not None:
        return None if env.strip().lower() in _OFF else Path(env)
    home = os.path.expanduser("~")
    if home.startswith("~"):  # no home folder: keep nothing
        return None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(home, ".cache")
    return Path(base) / "receptance" / "figures"


def limit_bytes() -> int:
    """The store's size limit [bytes] (``$RECEPTANCE_FIGURE_CACHE_MB``, default 256 MB)."""
    try:
        mb = float(os.environ.get("RECEPTANCE_FIGURE_CACHE_MB", "256"))
    except ValueError:
        mb = 256.0
    return int(max(0.0, mb) * 2**20)


def _entry(digest: str) -> Path | None:
    root = store_dir()
    return None if root is None else root / digest[:2] / digest


def fetch(digest: str, paths: Sequence[Path]) -> bool:
    """Copy the stored files of ``digest`` to ``paths`` (matched by file name).

    Returns
    -------
    bool
        Whether every one was there and copied (``False``: draw them).
    """
    entry = _entry(digest)
    if entry is None:
        return False
    try:
        sources = [entry / p.name for p in paths]
        if not all(s.is_file() for s in sources):
            return False
        for src, dst in zip(sources, paths, strict=True):
            dst.unlink(missing_ok=True)  # a hard link (an alias) is not written through
            shutil.copyfile(src, dst)
        os.utime(entry)  # used now: the last to go
    except OSError:
        return False
    return True


def keep(digest: str, paths: Sequence[Path]) -> None:
    """Store copies of ``paths`` under ``digest`` (nothing where the store is off or not
    writable: it only saves time)."""
    entry = _entry(digest)
    if entry is None:
        return
    tmp: Path | None = None
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".new-", dir=entry.parent))
        for p in paths:
            shutil.copyfile(p, tmp / p.name)
        if entry.exists():
            shutil.rmtree(entry, ignore_errors=True)
        os.replace(tmp, entry)
    except OSError:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def prune(limit: int | None = None) -> int:
    """Remove the least recently used entries until the store holds at most ``limit``
    bytes (default :func:`limit_bytes`); the bytes removed."""
    root = store_dir()
    if root is None or not root.is_dir():
        return 0
    limit = limit_bytes() if limit is None else limit
    entries = []
    total = 0
    for shard in root.iterdir():
        if not shard.is_dir():
            continue
        for entry in shard.iterdir():
            if entry.name.startswith(".new-"):  # being written
                continue
            try:
                size = sum(f.stat().st_size for f in entry.iterdir())
                entries.append((entry.stat().st_mtime, size, entry))
            except OSError:
                continue
            total += size
    removed = 0
    for _, size, entry in sorted(entries, key=lambda e: e[0]):
        if total - removed <= limit:
            break
        shutil.rmtree(entry, ignore_errors=True)
        removed += size
    return removed
