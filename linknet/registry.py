"""Registries: one per kind of method (joint detectors, body detectors, orderings, ground rules).

Each stage module owns the registry of its kind and registers every method in it, by name, next
to the code of the method; the config names a method by that name and is checked against the
registry when it is loaded, so a value outside it is a one-line error naming the key, and a new
method is one new entry::

    BODY_METHODS = Registry("body method")

    @BODY_METHODS.register("svm4")
    def ...

An entry is whatever the kind needs (a function, a small frozen dataclass of a method's
properties); the registry only keeps names in order and answers lookups.
"""

from __future__ import annotations

from dataclasses import field
from typing import Any, Generic, Iterator, TypeVar

from linknet.errors import LinknetError

T = TypeVar("T")


class Registry(Generic[T]):
    """Named entries of one kind, in registration order.

    Args:
        kind: what an entry is, in words ("body method"), for error messages.
    """

    def __init__(self, kind: str):
        self.kind = kind
        self._entries: dict[str, T] = {}

    def register(self, name: str, entry: T | None = None) -> Any:
        """Add ``entry`` under ``name``; without ``entry``, a decorator that adds what it decorates.

        Raises:
            ValueError: ``name`` is taken (two methods may not share a name).
        """
        def add(value: T) -> T:
            if name in self._entries:
                raise ValueError(f"{self.kind} {name!r} is registered twice")
            self._entries[name] = value
            return value

        if entry is not None:
            return add(entry)
        return add

    def names(self) -> tuple[str, ...]:
        return tuple(self._entries)

    def get(self, name: str, key: str | None = None) -> T:
        """The entry of ``name``; an unknown name is a :class:`LinknetError` naming ``key``."""
        if name not in self._entries:
            where = f"key '{key}': " if key else ""
            raise LinknetError(f"{where}unknown {self.kind} {name!r} (known: {', '.join(self._entries)})")
        return self._entries[name]

    def __getitem__(self, name: str) -> T:
        return self.get(name)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def items(self):
        return self._entries.items()

    def values(self):
        return self._entries.values()

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}: {', '.join(self._entries)})"


def choice(registry: Registry, default: str) -> Any:
    """A config field whose value must name an entry of ``registry`` (checked at load time)."""
    return field(default=default, metadata={"registry": registry})

