"""Real espeak-ng audio through the real recogniser: commands, noise, chatter, latency."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from tests.conftest import require_program

from comanip.cli import main
from comanip.language.parser import parse_command
from comanip.perception.speech.asr.base import recognise
from comanip.perception.speech.asr.sphinx import PocketsphinxRecogniser
from comanip.perception.speech.audio import (
    ArraySource,
    UtteranceSplitter,
    noise_floor,
    pink_noise,
    to_int16,
    write_wav,
)
from comanip.perception.speech.pipeline import SpeechPipeline

# What the simulated operators say, and a few more forms.
COMMANDS = ("move up", "move left", "move forward", "move backward", "move down",
            "move five centimeters right", "stop", "activate compliance controller",
            "allow compliance x y z", "follow my hand", "stop following", "approach",
            "open the gripper")
VOICES = (("en-us", 160), ("en-us+f3", 175), ("en-us+m3", 190))
UNRELATED = ("the weather is nice today", "I had coffee this morning", "where are my keys",
             "let's have lunch at noon", "this ply looks wrinkled", "turn on the lights",
             "what time is it", "please pass me the scissors", "the meeting starts at three",
             "I think we need more resin", "hold on a second", "that looks about right",
             "my hands are getting tired", "let me check the drawing",
             "how many plies are left")


def test_commands_in_three_voices_through_the_cli(clip, tmp_path: Path, capsys) -> None:
    paths = []
    for voice, rate in VOICES:
        for i, text in enumerate(COMMANDS):
            paths.append(write_wav(tmp_path / f"{voice}-{i}.wav", clip(text, voice, rate)))
    listing = tmp_path / "list.txt"
    listing.write_text("\n".join(map(str, paths)) + "\n")
    assert main(["speech", "recognize", "--file", str(listing), "--json",
                 "--backend", "pocketsphinx"]) == 0
    results = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert len(results) == len(COMMANDS) * len(VOICES)
    truth = [parse_command(t).to_json() for _ in VOICES for t in COMMANDS]
    exact = sum(r["command"] == t for r, t in zip(results, truth, strict=True))
    wrong = sum(r["command"] is not None and r["command"] != t
                for r, t in zip(results, truth, strict=True))
    assert set(results[0]) >= {"text", "command", "confidence", "rejected", "latency_ms"}
    # 32 of 39 with the confidence centre at 12 (34 at 10, which accepts more chatter): the
    # centre trades these against false accepts, on a calibration set of its own.
    assert exact >= 0.8 * len(results), (exact, len(results))
    assert wrong <= 2
    # Fed as it streams, the work left after the last sample is small.
    assert float(np.median([r["latency_ms"] for r in results])) < 100.0


def test_console_script_prints_one_json_object(clip, tmp_path: Path) -> None:
    exe = shutil.which("comanip", path=str(Path(sys.executable).parent))
    assert exe is not None
    wav = write_wav(tmp_path / "stop.wav", clip("stop"))
    done = subprocess.run([exe, "speech", "recognize", str(wav), "--json"],
                          capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["command"] == {"action": "stop"} and out["rejected"] is False
    assert 0.5 <= out["confidence"] <= 1.0 and 0.0 <= out["latency_ms"] < 100.0


def test_noise_alone_yields_nothing(recogniser: PocketsphinxRecogniser) -> None:
    rng = np.random.default_rng(3)
    n = 16000 * 6
    quiet = noise_floor(n, rng)
    loud = quiet + pink_noise(n, rng) * 32768 * 10 ** (-30 / 20)  # -30 dBFS of fan noise
    for noise in (quiet, loud):
        heard = list(SpeechPipeline(recogniser).run(ArraySource(to_int16(noise)).blocks()))
        assert [h.recognition.command for h in heard if not h.recognition.rejected] == []
    rec = recognise(recogniser, to_int16(loud))  # even decoded whole, it is not a command
    assert rec.rejected and rec.command is None


def test_unrelated_sentences_are_rejected(clip, recogniser: PocketsphinxRecogniser) -> None:
    accepted = [t for t in UNRELATED if not recognise(recogniser, clip(t)).rejected]
    assert len(accepted) <= 2, accepted  # <= 13 %; the benchmark measures the rate on more


def test_stream_of_commands_is_split_and_recognised(clip, recogniser) -> None:
    texts = ("move up", "open the gripper", "stop")
    stream = np.concatenate([clip(t) for t in texts])
    splitter = UtteranceSplitter()
    heard = list(SpeechPipeline(recogniser, splitter).run(ArraySource(stream).blocks()))
    commands = [h.recognition.command for h in heard if h.recognition.command is not None]
    assert commands == [parse_command(t) for t in texts]
    for h in heard:  # the endpointer decides about 0.9 window after the end of speech
        assert 0.0 <= h.decided_s - h.end_s <= splitter.window_s + 0.05


def test_whisper_backend_says_what_is_missing(tmp_path: Path, clip, capsys) -> None:
    wav = write_wav(tmp_path / "up.wav", clip("move up"))
    assert main(["speech", "recognize", str(wav), "--backend", "whisper", "--json",
                 "--whisper-model", str(tmp_path)]) == 2
    assert "not a CTranslate2 Whisper model directory" in capsys.readouterr().out
    (tmp_path / "model.bin").write_bytes(b"")
    try:
        import faster_whisper  # noqa: F401
    except ModuleNotFoundError:
        assert main(["speech", "recognize", str(wav), "--backend", "whisper",
                     "--whisper-model", str(tmp_path)]) == 2
        assert "pip install 'comanip[whisper]'" in capsys.readouterr().err


def test_snapping_a_free_transcript_to_the_nearest_command() -> None:
    from comanip.language.rules import canonical_phrases
    from comanip.perception.speech.asr.whisper import snap

    phrases = canonical_phrases()
    assert snap("Please open gripper.", phrases) == ("open gripper", pytest.approx(1 / 3))
    assert snap("Stop!", phrases) == ("stop", 0.0)
    text, dist = snap("where are my keys", phrases)
    assert text == "" and dist > 0.34


def test_backend_names_and_a_missing_whisper_model(monkeypatch) -> None:
    from comanip.errors import MissingDependencyError
    from comanip.perception.speech.asr import factory
    from comanip.perception.speech.audio import SpeechError

    with pytest.raises(SpeechError, match="unknown speech backend 'vosk'"):
        factory.make_recogniser("vosk")
    assert isinstance(factory.make_recogniser("pocketsphinx"), PocketsphinxRecogniser)
    # the extra not installed
    monkeypatch.setattr(factory, "packaged_whisper_model", lambda: None)
    for backend in ("whisper", "pocketsphinx+whisper"):
        with pytest.raises(MissingDependencyError, match=r"comanip\[whisper\]"):
            factory.make_recogniser(backend)


def test_frequency_warp_hears_a_high_voice_better(clip) -> None:
    """Vocal tract length normalisation: en-us+f4's formants sit above the model's
    speakers; dividing the frequency axis by 1.2 brings them closer (measured per clip:
    0.16 -> 0.48, 0.28 -> 0.47, 0.27 -> 0.36, 0.56 -> 0.65). A recogniser that may choose
    picks that warp as the speaker talks, and the model's own 1.0 for a plain voice."""
    from comanip.errors import ConfigError
    from comanip.perception.speech.asr.factory import make_recogniser
    from comanip.perception.speech.asr.sphinx_config import PocketsphinxConfig
    from comanip.perception.speech.grammar import interpret

    texts = ("move forward", "close gripper", "open the gripper",
             "activate compliance controller")

    def heard(recogniser: PocketsphinxRecogniser, voice: str, rate: int) -> list[float]:
        out = []
        for text in texts:
            recogniser.reset()
            rec = recognise(recogniser, clip(text, voice, rate))  # rejected or not
            right = interpret(rec.text).command == parse_command(text)
            out.append(rec.confidence if right else 0.0)
        return out

    # The warp alone (the dither also lifts this voice at 1.0: 0.16 -> 0.46 on the first).
    plain, warped = (PocketsphinxRecogniser(PocketsphinxConfig(
        frequency_warps=(w,), dither_below_speech_db=None)) for w in (1.0, 1.2))
    before, after = heard(plain, "en-us+f4", 140), heard(warped, "en-us+f4", 140)
    assert np.mean(after) > np.mean(before) + 0.1, (before, after)
    assert min(heard(warped, "en-us", 160)) > 0.5  # the plain voice still comes through

    choosing = make_recogniser()  # 1.0, 1.1, 1.2
    assert isinstance(choosing, PocketsphinxRecogniser) and choosing.warp == 1.0
    for text in (*texts, "move left", "approach", "follow my hand"):
        recognise(choosing, clip(text, "en-us+f4", 140))
    assert choosing.warp == 1.2
    choosing.reset()
    assert choosing.warp == 1.0
    with pytest.raises(ConfigError, match="frequency_warps"):
        PocketsphinxConfig(frequency_warps=(1.0, 2.0))
    with pytest.raises(ConfigError, match="frequency_warps"):
        PocketsphinxConfig(frequency_warps=())


def test_only_the_speakers_warp_is_decoded_to_the_end_before_the_command(clip) -> None:
    """finish() ends the pass at the speaker's warp alone; the other warps' passes end, and
    the session learns the warp and level, when the next utterance starts (or the session
    is asked): the same results, with two thirds of the decoding after the decision moved
    off the way from the end of speech to the command."""
    recogniser = PocketsphinxRecogniser()
    ended: list[float] = []
    for p in recogniser._passes:
        p.end = (lambda p=p, end=p.end: (ended.append(p.warp), end())[1])  # type: ignore
    rec = recognise(recogniser, clip("open the gripper", "en-us", 160))
    assert rec.text == "open the gripper" and ended == [1.0]  # the speaker's alone
    assert recogniser.speaker.utterances == 0  # not learned yet
    recogniser.start()
    assert ended == [1.0, 1.1, 1.2] and recogniser.speaker.utterances == 1
    recogniser.finish()
    assert recogniser.warp == 1.0 and recogniser.speaker.utterances == 2  # asking settles

    # The same session, heard again by a second recogniser, hears exactly the same.
    texts = ("move forward", "close gripper", "move left", "approach")
    first, second = PocketsphinxRecogniser(), PocketsphinxRecogniser()
    a = [recognise(first, clip(t, "en-us+f4", 140)) for t in texts]
    b = [recognise(second, clip(t, "en-us+f4", 140)) for t in texts]
    assert [(r.text, r.confidence) for r in a] == [(r.text, r.confidence) for r in b]
    assert first.warp == second.warp and first.speech_dbfs == second.speech_dbfs


def test_the_dither_lifts_clean_speech_over_a_quiet_floor(clip) -> None:
    """Over a room floor 35 dB under the speech, the model's front end takes logs of weak
    bands far below its training data; pink noise 30 dB under the speaker's level brings
    the right words' confidence up. The level is learned from the session's speech, not
    from a click, and the dither repeats exactly from one run to the next."""
    from comanip.errors import ConfigError
    from comanip.perception.speech.asr.sphinx_config import PocketsphinxConfig
    from comanip.perception.speech.audio import active_power
    from comanip.perception.speech.grammar import interpret

    # Measured: 0.42 -> 0.62 mean, "go back" 0 -> 0.79, "move left" 0 -> 0.18.
    texts = ("move forward", "open the gripper", "allow compliance x y z", "go back",
             "move left", "approach", "follow my hand", "stop following")

    def heard(recogniser: PocketsphinxRecogniser) -> list[float]:
        out = []
        for text in texts:
            rec = recognise(recogniser, clip(text, "en-029", 155))
            right = interpret(rec.text).command == parse_command(text)
            out.append(rec.confidence if right else 0.0)
        return out

    plain = PocketsphinxRecogniser(PocketsphinxConfig(dither_below_speech_db=None))
    dithered = PocketsphinxRecogniser(PocketsphinxConfig(dither_below_speech_db=30.0))
    assert dithered.speech_dbfs == -26.0  # P.56's nominal level until speech is heard
    before, after = heard(plain), heard(dithered)
    assert np.mean(after) > np.mean(before) + 0.1, (before, after)
    level = 10 * np.log10(active_power(clip("stop following", "en-029", 155)) / 32768.0**2)
    assert abs(dithered.speech_dbfs - level) < 3.0, (dithered.speech_dbfs, level)
    clicked = dithered.speech_dbfs
    recognise(dithered, noise_floor(8000, np.random.default_rng(1), -20.0)[:480])
    assert dithered.speech_dbfs == clicked  # 30 ms: too short to say how loud anyone is
    dithered.reset()
    assert dithered.speech_dbfs == -26.0
    # The dither is the same noise every run: a second recogniser hears exactly the same.
    # (Not after a reset: state inside pocketsphinx outlives it, with or without a dither.)
    again = PocketsphinxRecogniser(PocketsphinxConfig(dither_below_speech_db=30.0))
    assert heard(again) == after
    with pytest.raises(ConfigError, match="dither_below_speech_db"):
        PocketsphinxConfig(dither_below_speech_db=3.0)


def test_the_speakers_own_level_of_fit_shifts_the_confidence(clip) -> None:
    """flite's rms fits the model well: everything it says, chatter too, scores high
    against the phone loop. Once the session has accepted its commands, their mean llr
    stands for the speaker and raises the bar (by at most speaker_weight x
    speaker_bound_llr): "hold on a second", heard as "go down a centimeter", falls from
    0.48 to 0.32 (measured), while the commands stay over 0.9. en-us+f4 fits poorly: its
    shift goes the other way. What the session rejects does not teach it, and reset()
    forgets it."""
    from comanip.errors import ConfigError
    from comanip.perception.speech.asr.sphinx_config import PocketsphinxConfig
    from comanip.perception.speech.audio import in_room
    from comanip.perception.speech.tts import FliteSynthesiser

    require_program("flite")
    rms = FliteSynthesiser("rms")
    learning, fixed = PocketsphinxRecogniser(), PocketsphinxRecogniser(
        PocketsphinxConfig(speaker_weight=0.0))
    cap = learning.cfg.speaker_weight * learning.cfg.speaker_bound_llr
    heard: dict[str, list[tuple[str, float, bool]]] = {"learning": [], "fixed": []}
    for text in (*COMMANDS, "hold on a second", "what time is it", "where are my keys"):
        audio = in_room(rms.synthesise(text), np.random.default_rng(zlib.crc32(text.encode())))
        for name, r in (("learning", learning), ("fixed", fixed)):
            rec = recognise(r, audio)
            heard[name].append((rec.text, rec.confidence, rec.rejected))
    n = len(COMMANDS)
    assert learning.speaker.shift() == pytest.approx(cap) and fixed.speaker.shift() == 0.0
    assert heard["learning"][0] == heard["fixed"][0]  # nothing learned before the first
    for text, (got, confidence, rejected) in zip(COMMANDS, heard["learning"][:n], strict=True):
        assert got == text and confidence > 0.9 and not rejected
    chatter = list(zip(heard["learning"][n:], heard["fixed"][n:], strict=True))
    assert all(a[1] < b[1] for a, b in chatter), chatter
    assert np.mean([b[1] - a[1] for a, b in chatter]) > 0.05, chatter

    before = (learning.speaker.llr, learning.speaker.accepted)
    learning.start()  # settles the last (rejected) utterance
    assert (learning.speaker.llr, learning.speaker.accepted) == before
    learning.reset()
    assert learning.speaker.shift() == 0.0 and learning.speaker.accepted == 0

    f4 = PocketsphinxRecogniser()
    for text in COMMANDS:
        recognise(f4, clip(text, "en-us+f4", 140))
    f4.start()
    assert f4.speaker.accepted >= 2 and -cap <= f4.speaker.shift() < 0.0
    with pytest.raises(ConfigError, match="speaker_weight"):
        PocketsphinxConfig(speaker_weight=1.5)
    with pytest.raises(ConfigError, match="speaker_bound_llr"):
        PocketsphinxConfig(speaker_bound_llr=-1.0)
