"""Guard for numba's on-disk kernel cache (``cache=True``).

numba keys a cached kernel on its own file's time stamp and size only. A kernel that calls
a compiled function of another module (``ekf`` calls ``model.spring_torque_exact``) keeps
the callee it was compiled with when only the callee's file changes: after an edit of
``model.py`` alone, the estimator ran the old spring torque without a word. Here the
sources of both packages are hashed; when the hash differs from the one the cache was
built under, every cached kernel of the packages is dropped (numba compiles afresh).
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path
import tempfile

PACKAGES = ('vss_ros', 'vss_ros_sim')
STAMP = 'kernels.sha1'


def sources_hash(root: Path) -> str:
    """SHA-1 over the Python sources of ``PACKAGES`` under ``root`` (names and contents)."""
    h = hashlib.sha1()
    for pkg in PACKAGES:
        for p in sorted((root / pkg).rglob('*.py')):
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def drop_stale_kernels(root: Path | None = None) -> bool:
    """Drop the packages' cached kernels if their sources changed since they were cached.

    Returns True when kernels were dropped. A read-only install (nothing to write) is left
    as it is: numba then caches elsewhere, keyed the same way.
    """
    root = root or Path(__file__).resolve().parent.parent
    stamp = root / PACKAGES[0] / '__pycache__' / STAMP
    try:
        digest = sources_hash(root)
        if stamp.is_file() and stamp.read_text() == digest:
            return False
        for pkg in PACKAGES:
            for f in (root / pkg).rglob('__pycache__/*.nb[ic]'):
                f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=stamp.parent)
        with os.fdopen(fd, 'w') as out:
            out.write(digest)
        os.replace(tmp, stamp)
    except OSError:
        return False
    return True
