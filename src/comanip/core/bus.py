"""Typed topics and the in-process bus; the Zenoh transport (comanip.transport) has the same API.

A `Topic` names a channel and the one message type it carries (core/messages.py); every
topic is declared in `comanip.core.topics`. `LocalBus` delivers synchronously, on the
publisher's thread and in subscription order, so in-process runs stay deterministic.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

from comanip.errors import ComanipError

M = TypeVar("M")


class BusError(ComanipError, TypeError):
    """A message published on a topic of another type."""


@dataclass(frozen=True)
class Topic(Generic[M]):
    """A named channel carrying one message type."""

    name: str
    type: type[M]


class Bus(Protocol):
    """Publish and subscribe typed messages on topics."""

    def publish(self, topic: Topic[M], message: M) -> None:
        """Send a message to every subscriber of the topic."""

    def subscribe(self, topic: Topic[M], callback: Callable[[M], None]) -> None:
        """Call `callback(message)` for every message on the topic."""


class LocalBus:
    """The in-process bus: publish calls the subscribers at once, in subscription order."""

    def __init__(self) -> None:
        self._subscribers: dict[str, list[Callable[[object], None]]] = {}

    def publish(self, topic: Topic[M], message: M) -> None:
        """Send a message to every subscriber of the topic (a wrong type is a BusError)."""
        if type(message) is not topic.type:
            raise BusError(
                f"topic {topic.name!r} carries {topic.type.__name__}, got {type(message).__name__}"
            )
        for callback in self._subscribers.get(topic.name, ()):
            callback(message)

    def subscribe(self, topic: Topic[M], callback: Callable[[M], None]) -> None:
        """Call `callback(message)` for every message on the topic."""
        self._subscribers.setdefault(topic.name, []).append(callback)  # type: ignore[arg-type]
