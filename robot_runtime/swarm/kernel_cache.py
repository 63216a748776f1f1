"""Compiling model functions into the swarm kernel, and a Numba disk cache that notices their edits.

``compile_shared`` Numba-compiles functions of a model module from their own code, so the kernel
runs the very rules, motion and sound model that the controller and the plain path run.
Numba stamps a cached function with its own file only, but the kernel has those functions
compiled into it: an edit of ``chemotaxis_rules.py`` would otherwise leave a stale kernel in the
cache. ``SOURCES`` lists exactly the files compiled into the kernel plus the kernel itself (and its
random streams, ``streams.py``); the cache stamp of functions from those files hashes all of them,
and functions of any other file (the swarm world, for instance) keep Numba's own stamp.
``compile_shared`` refuses a module that is not in ``SOURCES``, so the list cannot fall behind what
the kernel compiles.
"""

from __future__ import annotations

import hashlib
import inspect
import types
from pathlib import Path

import numba as nb

from robot_runtime.core import geometry
from robot_runtime.model import chemotaxis_rules, motion, nest, sound_model, walls

COMPILED_MODULES = (geometry, chemotaxis_rules, walls, sound_model, nest, motion)
KERNEL_FILE = Path(__file__).resolve().with_name("kernel.py")
# The kernel's own compiled files (its random streams are compiled into it too).
KERNEL_FILES = (KERNEL_FILE, KERNEL_FILE.with_name("streams.py"))
SOURCES = tuple(Path(inspect.getfile(m)).resolve() for m in COMPILED_MODULES) + KERNEL_FILES


def _install_dependency_stamp() -> bool:
    """Add a hash of every file in ``SOURCES`` to the cache stamp of functions from those files.

    Returns whether caching can be on: if this Numba has no locator hook, it is off.
    """
    try:
        from numba.core import caching
    except ImportError:
        return False
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in SOURCES)).hexdigest()

    def locator(base):
        class Locator(base):
            def get_source_stamp(self):
                return (super().get_source_stamp(), digest)

            @classmethod
            def from_function(cls, py_func, py_file):
                if Path(py_file).resolve() not in SOURCES:
                    return None
                return super().from_function(py_func, py_file)

        Locator.__name__ = f"RobotRuntime{base.__name__}"
        return Locator

    try:
        bases = (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator, caching.UserWideCacheLocator)
        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # type: ignore[attr-defined]  # older Numba
        classes = impl._locator_classes
    except AttributeError:
        return False
    if not any(c.__name__.startswith("RobotRuntime") for c in classes):
        classes[:0] = [locator(b) for b in bases]
    return True


CACHE = _install_dependency_stamp()


def compile_shared(module, names, compiled=None, inline=False):
    """Numba-compile functions of ``module`` from their own code, calls between them compiled too.

    Each function is rebuilt over a copy of the module's globals in which the already compiled
    functions replace the Python ones, so ``block_decision`` calling ``block_gradient`` compiles as
    written; the source of the rules stays in one place.

    ``inline=True`` has Numba inline them into their callers: the kernel calls these once per robot
    and step, and a call that is not inlined (each function is its own compiled library, which
    LLVM does not inline across) spills every live floating-point register; that cost the kernel
    more than half its time. Only for functions of scalars: an inlined array argument is reference
    counted at every call.
    """
    if Path(module.__file__).resolve() not in SOURCES:
        raise ValueError(
            f"{module.__name__} is not in kernel_cache.SOURCES: its edits would not invalidate the cached kernel"
        )
    scope = dict(vars(module))
    scope.update(compiled or {})  # functions of other modules this one calls, compiled already
    out = {}
    for name in names:
        f = getattr(module, name)
        g = types.FunctionType(f.__code__, scope, f.__name__, f.__defaults__, f.__closure__)
        g.__qualname__ = f.__qualname__
        g.__module__ = f.__module__
        out[name] = scope[name] = nb.njit(cache=CACHE, inline="always" if inline else "never")(g)
    return out
