"""What the node tests share: `comanip node ROLE` as a subprocess, and an in-process bus whose
spin() runs a test's script."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import IO, Any

from comanip.core.bus import LocalBus


class NodeProcess:
    """A `comanip node ROLE` subprocess on loopback Zenoh (control listens, the others
    connect); threads collect its stdout and stderr lines, so a node that prints much never
    blocks on a full pipe. It inherits this environment (PYTHONPATH: the same comanip)."""

    def __init__(self, role: str, port: int, *args: str) -> None:
        endpoint = f"tcp/127.0.0.1:{port}"
        where = ["--listen", endpoint] if role == "control" else ["--connect", endpoint]
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "comanip.cli", "node", role, *where, *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        self.lines: list[str] = []  # stdout
        self.errors: list[str] = []  # stderr
        self._readers = [threading.Thread(target=self._read, args=(stream, into), daemon=True)
                         for stream, into in ((self.proc.stdout, self.lines),
                                              (self.proc.stderr, self.errors))]
        for reader in self._readers:
            reader.start()

    @staticmethod
    def _read(stream: IO[str] | None, into: list[str]) -> None:
        assert stream is not None
        for line in stream:
            into.append(line)

    def json(self) -> list[dict[str, Any]]:
        """The JSON lines printed so far."""
        return [json.loads(line) for line in list(self.lines) if line.startswith("{")]

    def read_until(self, text: str, timeout_s: float = 60.0) -> str:
        """The first stdout line that contains text, waiting up to timeout_s for it."""
        deadline = time.monotonic() + timeout_s
        while True:
            found = next((line for line in list(self.lines) if text in line), None)
            if found is not None:
                return found
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self._join()  # what it printed last is read
                found = next((line for line in self.lines if text in line), None)
                if found is not None:
                    return found
                raise AssertionError(f"no {text!r} in {self.lines[-5:]}; stderr: {self.stderr()}")
            time.sleep(0.02)

    def finish(self, timeout_s: float = 60.0) -> list[dict[str, Any]]:
        """Wait for the exit (killed past timeout_s: an AssertionError); the JSON lines."""
        try:
            self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.close()
            raise AssertionError(f"{self.proc.args[4]} did not exit within {timeout_s} s; "
                                 f"stderr: {self.stderr()}") from None
        self._join()
        return self.json()

    def close(self) -> None:
        """Kill it if it still runs, and reap it: nothing is left running."""
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        self._join()

    def _join(self) -> None:
        for reader in self._readers:
            reader.join(5.0)

    def stderr(self) -> str:
        """The end of what it printed on stderr."""
        return "".join(self.errors)[-2000:]


class ScriptedBus(LocalBus):
    """The in-process bus with the ZenohBus extras; spin() runs the test's script."""

    def __init__(self, script: Callable[[], None]) -> None:
        super().__init__()
        self.script = script

    def spin(self, timeout_s: float = 0.0) -> int:
        self.script()
        return 0

    def watch(self, on_change: Any) -> None:
        pass

    def announce(self) -> None:
        pass
