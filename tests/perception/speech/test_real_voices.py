"""Real human recordings (Debian's pocketsphinx-testdata and asterisk-core-sounds-en-wav)
through `comanip speech recognize --json`: the commands and answers heard exactly, the rest
rejected. Each clip's reading is printed (pytest -s) and shown on failure."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from tests.conftest import require_path

from comanip.cli import main
from comanip.perception.speech.asr.moonshine_model import packaged_moonshine_model
from comanip.perception.speech.audio import write_wav
from comanip.perception.speech.grammar import interpret
from comanip.perception.speech.recordings import REAL_CLIPS, missing_clips

require_path(packaged_moonshine_model(), "Moonshine base (moonshine-cpp)", "moonshine")
for _path in missing_clips():
    require_path(_path, "the real recordings of pocketsphinx-testdata and "
                 "asterisk-core-sounds-en-wav (scripts/setup.sh installs them)")


def _heard(backend: str, tmp_path: Path, capsys) -> list[dict]:
    paths = [write_wav(tmp_path / f"{i:02d}-{c.name}.wav", c.samples())
             for i, c in enumerate(REAL_CLIPS)]
    listing = tmp_path / "list.txt"
    listing.write_text("\n".join(map(str, paths)) + "\n")
    assert main(["speech", "recognize", "--file", str(listing), "--json",
                 "--backend", backend]) == 0
    results = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert len(results) == len(REAL_CLIPS)
    with capsys.disabled():
        for c, r in zip(REAL_CLIPS, results, strict=True):
            verdict = "rejected" if r["rejected"] else "ACCEPTED"
            print(f"\n  {backend}: {c.name} ({c.said!r}): {r['text']!r} {verdict} "
                  f"{r['confidence']:.2f}", end="")
    return results


def _right(meaning: str, r: dict) -> bool:
    want = interpret(meaning)
    got = r["command"]
    return not r["rejected"] and (
        (want.command is not None and got == want.command.to_json())
        or (want.answer is not None and got is None and r["answer"] == want.answer))


@pytest.mark.parametrize("backend", ["moonshine", "pocketsphinx+moonshine"])
def test_real_voices(backend: str, tmp_path: Path, capsys) -> None:
    results = _heard(backend, tmp_path, capsys)
    pairs = list(zip(REAL_CLIPS, results, strict=True))
    commands = [(c, r) for c, r in pairs if c.means is not None]
    others = [(c, r) for c, r in pairs if c.means is None]
    assert len(commands) == 2 and len(others) == len(REAL_CLIPS) - 2
    missed = [(c.name, r["text"]) for c, r in commands if not _right(c.means or "", r)]
    accepted = [(c.name, r["text"]) for c, r in others if not r["rejected"]]
    assert missed == [], missed
    assert accepted == [], accepted
