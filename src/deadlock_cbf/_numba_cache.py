"""Numba's on-disk cache, invalidated by any change to the package's compiled code.

Numba stamps a cached function with the source of its own file only, yet a cached function carries the compiled
code of everything it calls: the engine's drivers (:mod:`deadlock_cbf.kernel`) carry each formulation's rows and
every equation.  Editing an equation would then leave the cached drivers running the old one.  The locators below
stamp every function of this package with the sources of all its modules, plus the modules of formulations
registered from outside it (:func:`deadlock_cbf.kernel.register` adds them), so that any edit recompiles
everything that may depend on it.  Imported by ``deadlock_cbf/__init__.py`` before any compiled function exists.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from numba.core import caching

__all__ = ["EXTRA_SOURCES", "package_stamp"]

_PACKAGE = Path(__file__).resolve().parent

#: source files outside the package whose compiled code the package's drivers may carry (registered kernels)
EXTRA_SOURCES: set[str] = set()


def package_stamp() -> bytes:
    """A digest of every Python source of the package and of :data:`EXTRA_SOURCES` (memoized per mtime/size)."""
    files = sorted(str(p) for p in _PACKAGE.rglob("*.py")) + sorted(EXTRA_SOURCES)
    h = hashlib.sha256()
    for f in files:
        try:
            st = os.stat(f)
        except OSError:
            continue
        h.update(f.encode())
        h.update(caching._hash_source_file(f, st.st_mtime, st.st_size))
    return h.digest()


def _package_locator(base: type) -> type:
    class Locator(base):  # type: ignore[misc, valid-type]
        def get_source_stamp(self) -> bytes:
            return package_stamp()

        @classmethod
        def from_function(cls, py_func, py_file):  # noqa: ANN001, ANN206
            if not str(Path(py_file).resolve()).startswith(str(_PACKAGE)):
                return None
            return super().from_function(py_func, py_file)

    Locator.__name__ = Locator.__qualname__ = f"DeadlockCBF{base.__name__}"
    return Locator


_OURS = [_package_locator(b) for b in (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator,
                                       caching.UserWideCacheLocator)]
if not any(k.__name__.startswith("DeadlockCBF") for k in caching.CacheImpl._locator_classes):
    caching.CacheImpl._locator_classes[0:0] = _OURS
