"""A memo of bounded size for the package's module-level caches.

A module-level dict that memoises results grows for as long as the process lives (a notebook kernel, a
study's worker); :class:`BoundedCache` keeps at most ``maxsize`` entries and drops the least recently used
one beyond that. Its users cache deterministic values only, so a dropped entry is computed again to the same
numbers: the bound costs time, never results.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

V = TypeVar("V")


class BoundedCache(Generic[V]):
    """Least-recently-used memo of at most ``maxsize`` entries (``maxsize`` >= 1)."""

    def __init__(self, maxsize: int):
        if maxsize < 1:
            raise ValueError(f"a cache holds at least one entry, got maxsize={maxsize}")
        self.maxsize = maxsize
        self._data: OrderedDict[Hashable, V] = OrderedDict()

    def get_or_make(self, key: Hashable, make: Callable[[], V]) -> V:
        """The value cached under ``key``, else ``make()``, cached (dropping the least recently used entry
        when the cache is full)."""
        if key in self._data:
            self._data.move_to_end(key)
            return self._data[key]
        value = make()
        self._data[key] = value
        while len(self._data) > self.maxsize:
            self._data.popitem(last=False)
        return value

    def __contains__(self, key: Hashable) -> bool:
        return key in self._data

    def __len__(self) -> int:
        return len(self._data)

    def clear(self) -> None:
        self._data.clear()
