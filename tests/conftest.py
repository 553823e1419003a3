"""Shared fixtures, and `require` / `require_program` for what an extra or the set-up brings."""

from __future__ import annotations

import functools
import importlib
import json
import os
import re
import shutil
import sys
from collections.abc import Generator
from pathlib import Path
from types import ModuleType
from typing import Any, NoReturn

import pytest

DATA = Path(__file__).parent / "data"
SETUP_SH = Path(__file__).resolve().parents[1] / "scripts" / "setup.sh"


def in_ci() -> bool:
    """True where the CI variable is set (CI runs with CI=true)."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


@functools.cache
def setup_extras() -> frozenset[str]:
    """The extras scripts/setup.sh installs (so CI has them), read from its pip install line."""
    groups = re.findall(r"-e\s+['\"]?\.\[([A-Za-z0-9_,\s-]+)\]", SETUP_SH.read_text())
    return frozenset(name.strip() for group in groups for name in group.split(",") if name.strip())


def _missing(what: str, extra: str | None, why: str) -> NoReturn:
    """Skip, or in CI fail, when the set-up was meant to install `what` (extra None: always)."""
    if in_ci() and (extra is None or extra in setup_extras()):
        pytest.fail(f"{what} should be installed here (scripts/setup.sh) but {why}",
                    pytrace=False)
    pytest.skip(f"{what} is not installed: {why}", allow_module_level=True)


def require(module: str, extra: str) -> ModuleType:
    """Import an extra's module (e.g. require("mcap", extra="record")) instead of importorskip.

    Where it does not import the test skips, except in CI when scripts/setup.sh installs that
    extra: there a broken install fails the test rather than skipping it silently.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        _missing(f"{module} (extra {extra!r}: pip install 'comanip[{extra}]')", extra,
                 f"it does not import: {exc}")


def require_program(name: str) -> str:
    """The path of a program that scripts/setup.sh installs (e.g. flite); skip, in CI fail."""
    path = shutil.which(name)
    if path is None:
        _missing(f"the program {name!r}", None, "it is not on PATH")
    return path


def require_path(path: Path | None, what: str, extra: str | None = None) -> Path:
    """A file or folder that an extra (or, extra None, the set-up's system packages) brings;
    skip where it is missing, in CI fail."""
    if path is None or not path.exists():
        _missing(what, extra, f"{path or 'it'} does not exist")
    return path


@pytest.fixture(scope="session")
def impedance_golden() -> dict[str, Any]:
    """The reference controller's golden vectors (a copy of shared/reference)."""
    return json.loads((DATA / "impedance_golden.json").read_text())


# --- whole trials are slow ----------------------------------------------------------------
# Every TrialResult made in this process is counted (run_trial makes one per trial, however
# it was imported); a test that made one without the `slow` marker fails, so `make
# test-fast` (-m "not slow") stays fast. Trials in subprocesses or Ray workers are not seen:
# mark those tests by hand.
_TRIALS = [0]


def _count_trials() -> None:
    """Wrap TrialResult.__init__ once comanip.experiments.trial has been imported."""
    trial = sys.modules.get("comanip.experiments.trial")
    cls = getattr(trial, "TrialResult", None)
    if cls is None or getattr(cls.__init__, "_counted", False):
        return
    init = cls.__init__

    def counted(self: Any, *args: Any, **kwargs: Any) -> None:
        _TRIALS[0] += 1
        init(self, *args, **kwargs)

    counted._counted = True  # type: ignore[attr-defined]
    cls.__init__ = counted


def pytest_collection_finish(session: pytest.Session) -> None:
    """Count trials from the first test on (importing the trial module: about 1.4 s)."""
    if session.items:
        importlib.import_module("comanip.experiments.trial")
        _count_trials()


def _unmarked_trial(item: pytest.Item, before: int) -> None:
    if _TRIALS[0] > before and item.get_closest_marker("slow") is None:
        raise pytest.fail.Exception(
            f"{item.nodeid} runs a whole trial ({_TRIALS[0] - before} TrialResult): mark it "
            "@pytest.mark.slow (make test-fast skips those)", pytrace=False)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item: pytest.Item) -> Generator[None, None, None]:
    """Fixtures that run a trial count for the first test that uses them."""
    before = _TRIALS[0]
    yield
    _unmarked_trial(item, before)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item: pytest.Item) -> Generator[None, None, None]:
    """The test body."""
    before = _TRIALS[0]
    yield
    _unmarked_trial(item, before)
