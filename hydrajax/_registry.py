"""Named registries: the one mechanism by which a module makes something findable by
name (sweep model builders and metric kinds, sweep analyses, model-file formats).

    BUILDERS = Registry("model builder")

    @BUILDERS.register_class("valve_cylinder")
    class FullValveCylinderModel(AbstractModelBuilder): ...

    BUILDERS["valve_cylinder"]   # the instance; an unknown name raises KeyError
                                 # naming the known ones
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

T = TypeVar("T")


class Registry(Generic[T]):
    """Entries by name; registering a name twice is an error.

    Attributes:
        what: what an entry is, for messages (``"metric kind"``).
    """

    def __init__(self, what: str):
        self.what = what
        self._entries: dict[str, T] = {}

    def add(self, name: str, entry: T) -> T:
        if name in self._entries:
            raise ValueError(f"{self.what} {name!r} is already registered")
        self._entries[name] = entry
        return entry

    def register(self, name: str) -> Callable[[T], T]:
        """Decorator: register the decorated object itself under ``name``."""
        return lambda entry: self.add(name, entry)

    def register_class(self, name: str) -> Callable[[type], type]:
        """Class decorator: register an instance (made without arguments) under ``name``."""

        def deco(cls):
            self.add(name, cls())
            return cls

        return deco

    def __getitem__(self, name: str) -> T:
        try:
            return self._entries[name]
        except KeyError:
            raise KeyError(f"unknown {self.what} {name!r}; expected one of "
                           f"{sorted(self._entries)}") from None

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._entries))

    def names(self) -> list[str]:
        return sorted(self._entries)
