"""The Zenoh transport: the typed topics of comanip.core.topics between processes and hosts.

Each topic is the key `<namespace>/<topic name>`; payloads are `comanip.transport.codec`
bytes. Zenoh delivers on its own threads; `ZenohBus` decodes there and queues, and the
node's thread runs the callbacks in `spin()`, so a node's state is only touched by its own
thread (and the controller node stays on its loop's clock). All publishers are express
and of one priority. Messages of different keys can still arrive out of order (peers
routed both directly and through a router), so the simulated-clock handshake counts
what was sent rather than trusting the order (ClockAck.sent).

Liveliness: every node declares the token `<namespace>/alive/<role>` (`announce()`, once
it has subscribed); `watch()` reports
peers that appear and disappear (a crashed process's token goes with its session).
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable
from typing import Any, TypeVar

from comanip.core.bus import BusError, Topic
from comanip.errors import MissingDependencyError
from comanip.transport import codec
from comanip.transport.config import TransportConfig

M = TypeVar("M")
_Call = tuple[Callable[[Any], None], Any]


def _zenoh() -> Any:
    try:
        import zenoh
    except ImportError as exc:
        raise MissingDependencyError(
            "the Zenoh transport needs eclipse-zenoh: pip install 'comanip[transport]'"
        ) from exc
    return zenoh


class ZenohBus:
    """The Bus API over a Zenoh session; callbacks run in `spin()` on the caller's thread."""

    def __init__(self, config: TransportConfig, role: str) -> None:
        zenoh = _zenoh()
        self.config, self.role = config, role
        self.session = zenoh.open(config.to_zenoh())
        self._zenoh = zenoh
        self._publishers: dict[str, Any] = {}
        self._subscribers: list[Any] = []
        self._queue: queue.SimpleQueue[_Call] = queue.SimpleQueue()
        self._token: Any = None
        self._closed = False
        self.decode_errors = 0
        self.last_decode_error = ""

    def key(self, topic: Topic[Any]) -> str:
        """The Zenoh key of a topic."""
        return f"{self.config.namespace}/{topic.name}"

    def alive_key(self, role: str) -> str:
        """The liveliness token key of a node role."""
        return f"{self.config.namespace}/alive/{role}"

    # --- the Bus API ---------------------------------------------------------------------
    def publish(self, topic: Topic[M], message: M) -> None:
        """Encode and send a message (a wrong type is a BusError)."""
        if type(message) is not topic.type:
            raise BusError(
                f"topic {topic.name!r} carries {topic.type.__name__}, got {type(message).__name__}"
            )
        self.publish_bytes(topic, codec.encode(message))

    def publish_bytes(self, topic: Topic[Any], payload: bytes) -> None:
        """Send an encoded message."""
        publisher = self._publishers.get(topic.name)
        if publisher is None:
            publisher = self.session.declare_publisher(self.key(topic), express=True)
            self._publishers[topic.name] = publisher
        publisher.put(payload)

    def subscribe(self, topic: Topic[M], callback: Callable[[M], None]) -> None:
        """Queue every message of the topic for `callback`, run by `spin()`."""
        cls, put = topic.type, self._queue.put

        def on_sample(sample: Any) -> None:
            try:
                message = codec.decode(cls, sample.payload.to_bytes())
            except codec.CodecError as exc:  # a peer of another version: count, never crash
                self.decode_errors += 1
                self.last_decode_error = str(exc)
                return
            put((callback, message))

        self._subscribers.append(self.session.declare_subscriber(self.key(topic), on_sample))

    def subscribe_raw(self, key_expr: str, callback: Callable[[str, bytes], None]) -> None:
        """Queue every sample on a key expression as (key, payload) for `callback`."""
        put = self._queue.put

        def on_sample(sample: Any) -> None:
            put((lambda kv: callback(*kv), (str(sample.key_expr), sample.payload.to_bytes())))

        self._subscribers.append(self.session.declare_subscriber(key_expr, on_sample))

    # --- delivery ---------------------------------------------------------------------
    def spin(self, timeout_s: float = 0.0) -> int:
        """Run the queued callbacks, waiting up to timeout_s for the first; returns how many."""
        try:
            call = self._queue.get(timeout=timeout_s) if timeout_s > 0 else self._queue.get_nowait()
        except queue.Empty:
            return 0
        n = 0
        while True:
            callback, message = call
            callback(message)
            n += 1
            try:
                call = self._queue.get_nowait()
            except queue.Empty:
                return n

    def wait_until(self, done: Callable[[], bool], timeout_s: float,
                   poll_s: float = 0.05) -> bool:
        """Spin until done() (True) or timeout_s passes (False)."""
        deadline = time.monotonic() + timeout_s
        while not done():
            left = deadline - time.monotonic()
            if left <= 0:
                return done()
            self.spin(min(left, poll_s))
        return True

    # --- liveliness ---------------------------------------------------------------------
    def announce(self) -> None:
        """Declare this node alive; call it after subscribing: a peer that sees the token
        has seen the subscriptions too (one session's declarations arrive in order)."""
        if self._token is None:
            self._token = self.session.liveliness().declare_token(self.alive_key(self.role))

    def watch(self, on_change: Callable[[str, bool], None]) -> None:
        """Call on_change(role, alive) when another node's token appears or goes (queued)."""
        kind_put = self._zenoh.SampleKind.PUT
        prefix = self.alive_key("")
        put = self._queue.put

        def on_token(sample: Any) -> None:
            role = str(sample.key_expr)[len(prefix):]
            if role != self.role:
                put((lambda rc: on_change(*rc), (role, sample.kind == kind_put)))

        self._subscribers.append(
            self.session.liveliness().declare_subscriber(prefix + "*", on_token, history=True)
        )

    def close(self) -> None:
        """Undeclare everything and close the session (peers see the token go)."""
        if self._closed:
            return
        self._closed = True
        self.session.close()


class Peers:
    """Which node roles are alive, from liveliness; `lost` holds those that went away."""

    def __init__(self, bus: ZenohBus, on_lost: Callable[[str], None] | None = None) -> None:
        self.alive: set[str] = set()
        self.lost: set[str] = set()
        self._on_lost = on_lost
        bus.watch(self._changed)

    def _changed(self, role: str, alive: bool) -> None:
        if alive:
            self.alive.add(role)
            self.lost.discard(role)
            return
        self.alive.discard(role)
        self.lost.add(role)
        if self._on_lost is not None:
            self._on_lost(role)
