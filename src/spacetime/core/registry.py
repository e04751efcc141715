"""Registries by name: representations, solvers, objective terms. Each name is written once,
where the thing is defined; the command line, the scene schema and ``auto`` read the registry."""

from __future__ import annotations

import importlib
import pkgutil

from spacetime.core.errors import TaskError


class Registry:
    """Names → things of one kind, in the order they were registered."""

    def __init__(self, what: str):
        self.what = what  # "solver", "representation", … (for messages)
        self._items: dict = {}

    def add(self, name: str, item) -> None:
        if not name:
            raise ValueError(f"a {self.what} needs a name")
        if name in self._items and self._items[name] is not item:
            raise ValueError(f"two {self.what}s are named {name!r}")
        self._items[name] = item

    def get(self, name: str, field: str | None = None):
        """The thing registered as ``name``; a TaskError naming the field and the choices if none is."""
        try:
            return self._items[name]
        except (KeyError, TypeError):
            raise TaskError(
                f"unknown {self.what} {name!r}; choose one of " + ", ".join(self._items), field or self.what
            ) from None

    def names(self) -> tuple[str, ...]:
        return tuple(self._items)

    def items(self):
        return self._items.items()

    def __contains__(self, name) -> bool:
        return name in self._items

    def __iter__(self):
        return iter(self._items)


def import_modules(package: str, path, helpers: tuple[str, ...] = ()) -> None:
    """Import every module of a package (its ``__path__``), so that each registers what it
    defines: a new representation or solver is one new file, found by this. ``helpers``: modules
    that register nothing, left to be imported where they are used."""
    for info in sorted(pkgutil.iter_modules(path), key=lambda i: i.name):
        if not info.name.startswith("_") and info.name not in helpers:
            importlib.import_module(f"{package}.{info.name}")
