"""A tagged registry of task factories, the shape of dm_control's ``containers.TaggedTasks``.

Each domain module holds one ``SUITE = TaggedTasks()`` and decorates its factories with
``@SUITE.add("tag", ...)``; `regen_mj.tasks` collects every domain's SUITE. (dm_control's own
container is not imported: ``dm_control.utils.containers`` fails to import on its own under
Python 3.11, and ``dm_control.suite`` pulls in every suite domain and a GLFW warning.)
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Any


class TaggedTasks(Mapping[str, Callable[..., Any]]):
    """Task name -> factory, each factory with a set of tags (e.g. "benchmarking")."""

    def __init__(self) -> None:
        self._tasks: dict[str, Callable[..., Any]] = {}
        self._tags: dict[str, frozenset[str]] = {}

    def add(self, *tags: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
        """Decorator: register the factory under its function name with ``tags``."""

        def register(factory: Callable[..., Any]) -> Callable[..., Any]:
            self._tasks[factory.__name__] = factory
            self._tags[factory.__name__] = frozenset(tags)
            return factory

        return register

    def tagged(self, *tags: str) -> dict[str, Callable[..., Any]]:
        """The factories that carry every one of ``tags``."""
        wanted = set(tags)
        return {name: f for name, f in self._tasks.items() if wanted <= self._tags[name]}

    def __getitem__(self, name: str) -> Callable[..., Any]:
        return self._tasks[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._tasks)

    def __len__(self) -> int:
        return len(self._tasks)
