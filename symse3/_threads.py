"""Per-thread instances of objects that must not be shared between threads.

CasADi Functions evaluated through ``Function.__call__`` are reentrant (CasADi checks a memory
out per call, under a lock), but some objects are not: an IPOPT ``nlpsol`` instance, a
``FunctionBuffer``, and the work arrays handed to generated C. Each thread gets its own, built
on first use in that thread; results are then bit for bit those of a serial run.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class PerThread(Generic[T]):
    """``get()`` returns this thread's instance of ``factory()``, built on first use."""

    def __init__(self, factory: Callable[[], T]):
        self._factory = factory
        self._local = threading.local()

    def get(self) -> T:
        try:
            return self._local.value
        except AttributeError:
            value = self._local.value = self._factory()
            return value
