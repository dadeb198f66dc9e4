"""Numba's on-disk cache, invalidated by any change to the package's compiled code.

Numba stamps a cached function with the source of its own file only, yet a cached function carries the compiled
code of everything it calls: the engine's drivers (:mod:`deadlock_cbf.kernel`) carry each formulation's rows and
every equation.  Editing an equation would then leave the cached drivers running the old one.  The locators below
stamp every function of this package with the sources of all its modules, plus the modules of formulations
registered from outside it (:func:`deadlock_cbf.kernel.register` adds them), so that any edit recompiles
everything that may depend on it.  Imported by ``deadlock_cbf/__init__.py`` before any compiled function exists.

Specializations of the package's functions for a gains record defined outside the package (a formulation a user
registers) are not written to the cache: numba's index of a function pickles every cached signature, and a
process that cannot import the user's module could then not load the package's cache at all.  They compile once
per process instead.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

from numba.core import caching, types

__all__ = ["EXTRA_SOURCES", "add_source", "announce_compilation", "cache_is_warm", "package_stamp"]

_PACKAGE = Path(__file__).resolve().parent

#: source files outside the package whose compiled code the package's drivers may carry (registered kernels)
EXTRA_SOURCES: set[str] = set()


def add_source(fn: object) -> None:
    """Stamp the package's compiled functions with the source file of ``fn`` too (a compiled function from
    outside the package that the package's drivers will carry)."""
    import inspect

    path = inspect.getsourcefile(getattr(fn, "py_func", fn))  # type: ignore[arg-type]
    if path:
        EXTRA_SOURCES.add(str(Path(path).resolve()))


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
    class Locator(base):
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
    caching.CacheImpl._locator_classes[0:0] = _OURS  # type: ignore[assignment]


def _foreign(t: Any) -> bool:
    """A record type of a class defined outside this package (possibly nested in tuples)."""
    if isinstance(t, (types.NamedTuple, types.NamedUniTuple)):
        if not t.instance_class.__module__.startswith("deadlock_cbf"):
            return True
    return isinstance(t, types.BaseTuple) and any(_foreign(e) for e in getattr(t, "types", ()))


_save = caching.Cache._save_overload


def _save_unless_foreign(self: Any, sig: Any, data: Any) -> None:
    if type(self._impl.locator).__name__.startswith("DeadlockCBF") and any(_foreign(t) for t in sig):
        return
    _save(self, sig, data)


if getattr(_save, "__name__", "") != "_save_unless_foreign":
    caching.Cache._save_overload = _save_unless_foreign  # type: ignore[method-assign]


def cache_is_warm() -> bool:
    """Whether the on-disk cache holds the engine's kernels for the installed sources (False: the next run compiles
    them, about a minute on a 2-core machine).  Reads numba's cache index of the drivers; True when unsure."""
    try:
        from . import kernel

        entries: tuple[Any, ...] = (kernel._solve_serial, kernel._rows, kernel.single)  # a run's top-level calls
        return any(f._cache._cache_file._load_index() for f in entries)
    except Exception:  # noqa: BLE001 - numba internals: never let the check itself fail a run
        return True


def announce_compilation(stream: Any = None) -> bool:
    """Print one line if the kernels are about to be compiled; returns whether it did."""
    import sys

    if cache_is_warm():
        return False
    print("deadlock-cbf: compiling the kernels (once per install or upgrade, about a minute on 2 cores) ...",
          file=stream or sys.stderr, flush=True)
    return True
