"""Convenience methods of low layers, implemented by high ones.

``Task.solve``, ``Motion.save``, ``Motion.view`` … are where a user looks for them, but what they
do lives layers above (the solvers, the file formats, the viewer). So a low layer calls
``implementation(name)``, and the package's top level (``spacetime/__init__.py``) installs the
resolver that finds it in ``spacetime.api`` on first use. The import arrows still run downwards:
nothing here or in the layers that call it imports what it delegates to.
"""

from __future__ import annotations

from collections.abc import Callable

_resolver: Callable[[str], Callable] | None = None


def install(resolver: Callable[[str], Callable]) -> None:
    """Set the function that maps a convenience's name to its implementation."""
    global _resolver
    _resolver = resolver


def implementation(name: str) -> Callable:
    """The implementation of the convenience ``name`` (e.g. "solve")."""
    if _resolver is None:  # importing any part of spacetime runs its top level, which installs it
        raise RuntimeError(f"spacetime's top level did not install its conveniences; cannot run {name!r}")
    return _resolver(name)
