"""The TTS node: queued, one utterance at a time, urgent messages cut in; WAV output."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from comanip.cli import main
from comanip.core.messages import Reply, ReplyKind
from comanip.perception.speech.audio import active_power, read_wav
from comanip.perception.speech.tts import EspeakSynthesiser, TtsNode, WavPlayer


def test_queue_plays_in_order_without_overlap(tmp_path: Path) -> None:
    tts = TtsNode(EspeakSynthesiser(rate_wpm=300), WavPlayer(tmp_path))
    for text in ("moving up", "moved up", "holding"):
        tts.on_reply(Reply(0.0, text, ReplyKind.INFO))
    assert tts.wait_idle(20.0)
    tts.close()
    spoken = tts.spoken
    assert [s.text for s in spoken] == ["moving up", "moved up", "holding"]
    assert not any(s.cut for s in spoken)
    for a, b in zip(spoken, spoken[1:], strict=False):
        assert b.start_s >= a.end_s  # never two at once
    for s in spoken:
        assert abs((s.end_s - s.start_s) - s.length_s) < 0.15  # played in real time


def test_urgent_message_cuts_in(tmp_path: Path) -> None:
    player = WavPlayer(tmp_path)
    tts = TtsNode(EspeakSynthesiser(), player)
    tts.say("moving forward thirty centimeters towards the mold")
    tts.say("this one is dropped")
    import time

    time.sleep(0.6)  # the first is playing
    tts.on_reply(Reply(1.0, "stopping", ReplyKind.ACCEPTED, urgent=True))
    tts.on_reply(Reply(1.0, "stopped, holding", ReplyKind.DONE, urgent=True))
    assert tts.wait_idle(20.0)
    tts.close()
    texts = [s.text for s in tts.spoken]
    assert texts == ["moving forward thirty centimeters towards the mold", "stopping",
                     "stopped, holding"]
    first, urgent = tts.spoken[0], tts.spoken[1]
    assert first.cut and 0.3 <= first.played_s <= 1.2 < first.length_s
    assert not urgent.cut and urgent.start_s >= first.end_s
    assert urgent.start_s - first.start_s < 1.3  # cut in at once, not after the sentence
    # What was written is what was heard: the first file holds only the part played.
    seconds = [read_wav(p).size / 16000 for p in player.files]
    assert abs(seconds[0] - first.played_s) < 0.05


def test_say_writes_a_wav(tmp_path: Path) -> None:
    out = tmp_path / "say.wav"
    assert main(["speech", "say", "moving up twenty centimeters", "--out", str(out)]) == 0
    x = read_wav(out)
    assert 1.0 <= x.size / 16000 <= 3.0
    level_dbfs = 10 * np.log10(active_power(x) / 32768**2)
    assert -30.0 <= level_dbfs <= 0.0
