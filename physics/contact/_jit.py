"""A typed ``njit`` decorator: numba when it is installed, plain Python otherwise.

The per-sample contact and sensor loops carry history (play operators, Prony states,
stick/slip), so they cannot be vectorised; numba compiles them (cached on disk) to meet the
100× real-time budget. Without numba the same code runs as Python, only slower.

numba keys a cached kernel on its own source file only, not on the files of the compiled
helpers it calls (``chain.run`` inlines ``element`` and ``friction``). So at import the
caches next to our kernels are dropped whenever any of those sources changed.
"""

from __future__ import annotations

import contextlib
import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

_KERNEL_DIRS = (Path(__file__).parent, Path(__file__).parent.parent / "sensors")

F = TypeVar("F", bound=Callable[..., Any])

_numba_njit: Any
try:  # numba is a declared dependency; the fallback keeps a bare checkout importable
    from numba import njit as _numba_njit
except ImportError:  # pragma: no cover - exercised only without numba
    _numba_njit = None


def _purge_stale_caches() -> None:
    """Delete the numba caches of our kernels when any kernel source changed."""
    digest = hashlib.sha256()
    for folder in _KERNEL_DIRS:
        for path in sorted(folder.glob("*.py")):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    stamp = digest.hexdigest()
    for folder in _KERNEL_DIRS:
        cache = folder / "__pycache__"
        marker = cache / "numba-sources.sha256"
        with contextlib.suppress(OSError):  # read-only install: numba caches elsewhere
            if marker.is_file() and marker.read_text() == stamp:
                continue
            for path in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
                path.unlink()
            cache.mkdir(exist_ok=True)
            marker.write_text(stamp)


if _numba_njit is not None:
    _purge_stale_caches()


def njit(func: F) -> F:
    """Compile ``func`` with numba (nopython, cached, no fastmath) when numba is available."""
    if _numba_njit is None:  # pragma: no cover
        return func
    # fastmath stays off: the same seed must give the same bytes on every machine.
    return cast(F, _numba_njit(cache=True, nogil=True)(func))


def has_numba() -> bool:
    """Return whether the loops are compiled (False: running as plain Python)."""
    return _numba_njit is not None
