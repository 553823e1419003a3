"""Noise suppression: engaged only in noise, takes the noise out, and hears more commands."""

from __future__ import annotations

import zlib

import numpy as np
import pytest
from tests.conftest import require_program

from comanip.errors import ConfigError
from comanip.language.parser import parse_command
from comanip.perception.speech.asr.sphinx import PocketsphinxRecogniser
from comanip.perception.speech.audio import (
    ArraySource,
    active_power,
    in_room,
    noise_floor,
    pink_noise,
)
from comanip.perception.speech.denoise import NoiseSuppressor, SuppressorConfig
from comanip.perception.speech.pipeline import SpeechPipeline
from comanip.perception.speech.tts import FliteSynthesiser


def _db(x: np.ndarray) -> float:
    return float(10 * np.log10(np.mean(x.astype(np.float64) ** 2)))


def test_a_quiet_room_passes_unchanged_and_noise_is_taken_out(speech) -> None:
    rng = np.random.default_rng(3)
    quiet = in_room(speech("move up"), rng)
    suppressor = NoiseSuppressor()
    assert np.array_equal(suppressor.clip(quiet), quiet) and suppressor.engaged_s == 0.0
    assert suppressor.floor_dbfs < -55.0

    # 2 s of noise, then a command in it at 10 dB: the suppressor has learned the noise.
    said = np.asarray(speech("move left twenty centimeters"), dtype=np.float64)
    gain = np.sqrt(active_power(said) / 10)
    noise = pink_noise(2 * 16000 + said.size, rng) * gain
    noisy = noise.copy()
    noisy[32000:] += said
    noisy = np.clip(noisy, -32768, 32767).astype(np.int16)
    suppressor = NoiseSuppressor()
    out = np.concatenate([suppressor.process(noisy[i : i + 480])  # microphone blocks
                          for i in range(0, noisy.size, 480)] + [suppressor.flush()])
    assert out.size == noisy.size and suppressor.engaged_s > 2.0
    assert -40.0 < suppressor.floor_dbfs < -25.0
    # In the last second of the noise alone: at least 10 dB less, but not digital silence
    # (the comfort floor, -55 dBFS, is under it).
    pause = slice(16000, 32000)
    assert _db(out[pause]) < _db(noisy[pause]) - 10.0
    assert _db(out[pause]) > _db(noise_floor(16000, rng)) - 3.0
    # The speech is kept: its level within 3 dB.
    assert abs(_db(out[32000:]) - _db(noisy[32000:])) < 3.0
    # Blocks of any size give the same stream as one block.
    again = NoiseSuppressor()
    odd = np.concatenate([again.process(noisy[i : i + 333]) for i in range(0, noisy.size, 333)]
                         + [again.flush()])
    assert np.array_equal(odd, out)


def test_suppression_hears_more_commands_in_noise() -> None:
    """flite's slt puts most of its energy below 300 Hz, so pink noise at 15 dB under its
    level drowns its formants: 1 of 24 commands without suppression, 18 with it (at 20 dB:
    17 and 21)."""
    require_program("flite")
    voice = FliteSynthesiser("slt")
    phrases = ["move up", "move left twenty centimeters", "open the gripper",
               "close the gripper", "move forward", "go home", "move down five centimeters",
               "follow my hand", "stop following", "move backward", "move right", "go slower"]
    exact = {}
    for on in (False, True):
        recogniser, suppressor = PocketsphinxRecogniser(), NoiseSuppressor() if on else None
        hits = 0
        for k, text in enumerate(phrases * 2):
            rng = np.random.default_rng(zlib.crc32(text.encode()) + k)
            clip = in_room(voice.synthesise(text), rng, 15.0)
            heard = [h for h in SpeechPipeline(recogniser, suppression=suppressor).run(
                ArraySource(clip).blocks()) if not h.recognition.rejected]
            hits += bool(heard) and heard[-1].recognition.command == parse_command(text)
        exact[on] = hits
    assert exact[True] >= 15 and exact[True] >= exact[False] + 10, exact


def test_suppressor_config_is_checked() -> None:
    for bad in (dict(level=5), dict(floor_dbfs=3.0), dict(engage_above_dbfs=-120.0),
                dict(floor_window_s=0.0)):
        with pytest.raises(ConfigError):
            SuppressorConfig(**bad)
    off = NoiseSuppressor(SuppressorConfig(level=0))
    x = pink_noise(1000, np.random.default_rng(1)).astype(np.int16)
    assert np.array_equal(off.clip(x), x)


def test_the_cli_suppresses_a_noisy_file_and_can_turn_it_off(speech, tmp_path, capsys) -> None:
    """`speech recognize` hears a file whole: the suppressor learns its noise first."""
    import json

    from comanip.cli import main
    from comanip.perception.speech.audio import write_wav

    said = speech("follow my hand")
    clip = in_room(said, np.random.default_rng(8), 15.0, lead_s=1.0)
    path = write_wav(tmp_path / "noisy.wav", clip)
    results = {}
    for level in ("2", "0"):
        main(["speech", "recognize", str(path), "--json", "--noise-suppression", level,
              "--backend", "pocketsphinx"])
        results[level] = json.loads(capsys.readouterr().out)
    assert results["2"]["text"] == "follow my hand" and not results["2"]["rejected"], results
    assert results["2"]["confidence"] > results["0"]["confidence"] + 0.5, results
    assert main(["speech", "recognize", str(path), "--noise-suppression", "7"]) == 2
