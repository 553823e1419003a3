"""Fixtures of the robot tests: the fake franky."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest


@pytest.fixture(scope="session")
def fake_franky() -> ModuleType:
    """tests/robot/fake_franky.py as a module (the tests are not a package)."""
    spec = importlib.util.spec_from_file_location(
        "fake_franky", Path(__file__).with_name("fake_franky.py"))
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses resolve their annotations through it
    spec.loader.exec_module(module)
    return module
