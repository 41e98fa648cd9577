"""numba's on-disk kernel cache (``cache=True``) for the packages, stamped with all their sources.

numba stamps a cached kernel with its own file's contents only. A kernel that calls a
compiled function of another module (the estimator calls ``model.spring_torque_exact``)
keeps the callee it was compiled with when only the callee's file changes: after an edit of
``model.py`` alone, the estimator would run the old spring torque without a word. The locators
here take the place of numba's for the files of ``PACKAGES`` (the same cache directories)
and stamp every kernel with a hash of all the packages' sources instead: after an edit
anywhere, each cached kernel of the packages is stale for numba, which compiles it afresh
and overwrites the entry. Nothing is deleted, and no file is touched at import.

``register`` (``import vss_ros`` calls it) puts them at the front of numba's locator list
when numba's caching module is imported, so a process that runs no kernel (the bridge, the
recorder) does not load numba for it.
"""
from __future__ import annotations

import functools
import hashlib
import importlib.abc
import importlib.util
from pathlib import Path
import sys

PACKAGES = ('vss_ros', 'vss_ros_sim')
ROOT = Path(__file__).resolve().parent.parent     # the directory that holds PACKAGES
NUMBA_CACHING = 'numba.core.caching'


def sources_hash(root: Path = ROOT) -> str:
    """SHA-1 over the Python sources of ``PACKAGES`` under ``root`` (names and contents)."""
    h = hashlib.sha1()
    for pkg in PACKAGES:
        for p in sorted((root / pkg).rglob('*.py')):
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


@functools.cache
def sources_stamp() -> str:
    """``sources_hash`` of this installation: computed for the first kernel, then kept."""
    return sources_hash(ROOT)


def in_packages(py_file: str) -> bool:
    """True for a file of ``PACKAGES`` under ``ROOT``."""
    path = Path(py_file).resolve()
    return any(path.is_relative_to(ROOT / pkg) for pkg in PACKAGES)


@functools.cache
def locators(caching) -> tuple[type, ...]:
    """numba's file-backed locators (in numba's order: ``NUMBA_CACHE_DIR``, the source's
    ``__pycache__``, the user's cache directory), each for the packages' files only and
    stamped with ``sources_stamp``. ``caching``: the module ``numba.core.caching``."""

    class PackagesStamp:
        def get_source_stamp(self):
            return sources_stamp()

        @classmethod
        def from_function(cls, py_func, py_file):
            if not in_packages(py_file):
                return None                   # not ours: numba's own locators decide
            return super().from_function(py_func, py_file)

    bases = (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator,
             caching.UserWideCacheLocator)
    return tuple(type(f'Packages{b.__name__}', (PackagesStamp, b), {'__module__': __name__})
                 for b in bases)


def _put_first(caching) -> None:
    classes = caching.CacheImpl._locator_classes
    ours = locators(caching)
    if not set(ours) <= set(classes):
        classes[:0] = ours


class _AfterImport(importlib.abc.Loader):
    """numba's caching module's own loader, then ``_put_first``."""

    def __init__(self, loader) -> None:
        self._loader = loader

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module) -> None:
        self._loader.exec_module(module)
        _put_first(module)

    def __getattr__(self, name):                # get_source etc. for tracebacks
        return getattr(self._loader, name)


class _Hook(importlib.abc.MetaPathFinder):
    """Finds ``numba.core.caching`` once, as the other finders do, with ``_AfterImport``."""

    def find_spec(self, name, path, target=None):
        if name != NUMBA_CACHING:
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            spec.loader = _AfterImport(spec.loader)
        return spec


def register() -> None:
    """The packages' locators first in numba's list: now if numba's caching module is
    loaded, else as soon as it is (before any kernel of the packages is decorated)."""
    caching = sys.modules.get(NUMBA_CACHING)
    if caching is not None:
        _put_first(caching)
    elif not any(isinstance(f, _Hook) for f in sys.meta_path):
        sys.meta_path.insert(0, _Hook())
