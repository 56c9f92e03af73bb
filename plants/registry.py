"""A small name -> entry registry with typed errors and near-miss suggestions, filled by plug-ins.

A registry may name a ``discover`` step: on its first lookup it imports the plug-in packages that
register into it (every robot folder under ``plants/``, every study under ``studies/``), so the code
that reads a registry never imports, or names, what fills it.
"""

from __future__ import annotations

import difflib
import importlib
import pkgutil
from collections.abc import Callable, Iterator, Mapping
from typing import Generic, TypeVar

T = TypeVar("T")


class UnknownNameError(KeyError):
    """A name that is not registered; the message names the allowed ones and the nearest."""

    def __init__(self, kind: str, name: str, known: list[str]):
        self.kind, self.name, self.known = kind, name, sorted(known)
        near = difflib.get_close_matches(name, self.known, n=1)
        hint = f" Did you mean '{near[0]}'?" if near else ""
        super().__init__(f"Unknown {kind} '{name}'. Allowed: {', '.join(self.known)}.{hint}")

    def __str__(self) -> str:  # KeyError would quote the message
        return self.args[0]


class Registry(Mapping[str, T], Generic[T]):
    """Entries registered by name (``@REG.add("name")``); duplicate names raise. ``discover`` runs once,
    before the first lookup, to import the modules that register entries."""

    def __init__(self, kind: str, discover: Callable[[], None] | None = None):
        self.kind = kind
        self._entries: dict[str, T] = {}
        self._discover = discover

    def _discovered(self) -> dict[str, T]:
        if self._discover is not None:
            discover, self._discover = self._discover, None
            try:
                discover()
            except BaseException:  # a plug-in that fails to import: say so on every lookup, not once
                self._discover = discover
                raise
        return self._entries

    def add(self, name: str) -> Callable[[T], T]:
        def register(entry: T) -> T:
            if name in self._entries:
                raise ValueError(f"{self.kind} '{name}' is registered twice")
            self._entries[name] = entry
            return entry

        return register

    def __getitem__(self, name: str) -> T:
        entries = self._discovered()
        try:
            return entries[name]
        except KeyError:
            raise UnknownNameError(self.kind, name, list(entries)) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._discovered())

    def __len__(self) -> int:
        return len(self._discovered())


def import_subpackages(package: str, skip: tuple[str, ...] = ()) -> Callable[[], None]:
    """A ``discover`` step: import every subpackage of ``package`` (by name) but those in ``skip``."""

    def discover() -> None:
        root = importlib.import_module(package)
        for info in sorted(pkgutil.iter_modules(root.__path__), key=lambda m: m.name):
            if info.ispkg and info.name not in skip and not info.name.startswith("_"):
                importlib.import_module(f"{package}.{info.name}")

    return discover


# name -> WalkingRobot subclass (with a ``Params`` dataclass); each robot's folder registers itself
ROBOTS: Registry = Registry("robot", discover=import_subpackages("plants", skip=("engines",)))
