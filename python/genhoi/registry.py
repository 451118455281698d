"""Backends chosen by name: one :class:`Registry` per extension point (depth estimators, hand detectors,
key-frame selectors, video and motion sources, controllers, presets).

A registry maps a name to a factory. Built-in entries are ``"module:attribute"`` strings imported on first use,
so optional dependencies (onnxruntime, openai, the Seedance SDK, …) are imported only by the backend that
needs them; :meth:`Registry.register` adds a factory at run time. Every registry answers an unknown name with
the same error, :class:`~genhoi.errors.UnknownNameError` (also a ``KeyError`` and a ``ValueError``), naming the
kind of backend and the known names.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from importlib import import_module
from typing import Any, Generic, TypeVar

from .errors import UnknownNameError

T = TypeVar("T")


class Registry(Generic[T]):
    """Named factories of one kind of backend.

    Args:
        kind: what the entries are (``"depth estimator"``), used in the error for an unknown name.
        builtins: name → ``"module:attribute"`` (an attribute path, e.g. ``"Class.from_twin"``) of the built-in
            factories, imported on first use.
    """

    def __init__(self, kind: str, builtins: dict[str, str] | None = None) -> None:
        self.kind = kind
        self._targets: dict[str, str] = dict(builtins or {})
        self._factories: dict[str, Callable[..., T]] = {}

    def register(self, name: str, factory: Callable[..., T]) -> None:
        """Makes ``factory(**config)`` available as :meth:`create` ``(name, **config)``."""
        self._factories[name] = factory

    def names(self) -> tuple[str, ...]:
        """The registered and built-in names, sorted."""
        return tuple(sorted(set(self._factories) | set(self._targets)))

    def factory(self, name: str) -> Callable[..., T]:
        """The factory called ``name``; :class:`~genhoi.errors.UnknownNameError` if there is none."""
        if name not in self._factories:
            target = self._targets.get(name)
            if target is None:
                raise UnknownNameError(f"{self.kind}: unknown name '{name}' (known: {', '.join(self.names())})")
            module_name, attribute = target.split(":")
            value: Any = import_module(module_name)
            for part in attribute.split("."):
                value = getattr(value, part)
            self._factories.setdefault(name, value)
        return self._factories[name]

    def create(self, name: str, **config: Any) -> T:
        """``factory(name)(**config)``."""
        return self.factory(name)(**config)

    def __contains__(self, name: object) -> bool:
        return name in self._factories or name in self._targets

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {list(self.names())})"


__all__ = ["Registry"]
