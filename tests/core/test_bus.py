"""The in-process bus and the topic table."""

from __future__ import annotations

import pytest

from comanip.core import topics
from comanip.core.bus import BusError, LocalBus
from comanip.core.messages import ClockTick, Reply, ReplyKind


def test_local_bus_delivers_in_subscription_order_and_checks_types() -> None:
    bus, got = LocalBus(), []
    bus.subscribe(topics.REPLIES, lambda r: got.append(("a", r.text)))
    bus.subscribe(topics.REPLIES, lambda r: got.append(("b", r.text)))
    bus.publish(topics.REPLIES, Reply(0.0, "hi", ReplyKind.INFO))
    bus.publish(topics.CLOCK, ClockTick(0.0, 0.01))  # nobody listens
    assert got == [("a", "hi"), ("b", "hi")]
    with pytest.raises(BusError, match="carries Reply, got ClockTick"):
        bus.publish(topics.REPLIES, ClockTick(0.0, 0.01))  # type: ignore[arg-type]


def test_topic_names_are_unique_and_found() -> None:
    names = [t.name for t in topics.ALL]
    assert len(set(names)) == len(names) == 10
    assert topics.by_name("control/robot_state") is topics.ROBOT_STATE
    with pytest.raises(KeyError, match="topics: perception/commands"):
        topics.by_name("nope")
