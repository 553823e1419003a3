"""Fixtures of the transport tests."""

from __future__ import annotations

import socket

import pytest


@pytest.fixture
def port() -> int:
    """A free TCP port on loopback."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
