"""WAV files, levels and noise: the audio helpers the recogniser and the benchmark rely on."""

from __future__ import annotations

import wave
from pathlib import Path

import numpy as np
import pytest

from comanip.perception.speech.audio import (
    AudioError,
    active_power,
    in_room,
    noise_floor,
    read_wav,
    speech_bounds,
    write_wav,
)


def test_wav_round_trip_resamples_and_mixes_down(tmp_path: Path) -> None:
    t = np.arange(22050) / 22050
    tone = (8000 * np.sin(2 * np.pi * 440 * t)).astype("<i2")
    path = tmp_path / "stereo.wav"
    with wave.open(str(path), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(22050)
        w.writeframes(np.repeat(tone, 2).tobytes())
    x = read_wav(path)
    assert x.size == 16000 and x.dtype == np.int16  # 1 s at 16 kHz
    assert abs(float(np.sqrt(active_power(x))) - 8000 / np.sqrt(2)) < 100
    back = read_wav(write_wav(tmp_path / "mono.wav", x))
    assert np.array_equal(back, x)


def test_unsupported_wav_is_named(tmp_path: Path) -> None:
    path = tmp_path / "8bit.wav"
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(1)
        w.setframerate(8000)
        w.writeframes(bytes(800))
    with pytest.raises(AudioError, match="8-bit samples: only 16-bit PCM"):
        read_wav(path)
    with pytest.raises(AudioError, match="cannot read"):
        read_wav(tmp_path / "missing.wav")


def test_noise_floor_and_snr_are_what_they_say() -> None:
    rng = np.random.default_rng(0)
    floor = noise_floor(16000 * 4, rng, level_dbfs=-55.0)
    assert abs(10 * np.log10(np.mean(floor**2) / 32768**2) + 55.0) < 0.1
    speech = np.zeros(16000)
    speech[4000:12000] = 6000 * np.sin(np.arange(8000) * 0.2)
    clip = in_room(speech, rng, snr_db=10.0, lead_s=0.5, tail_s=0.5)
    assert clip.size == 16000 * 2
    noise = clip[: 8000].astype(float)  # the lead: floor + noise only
    snr = 10 * np.log10(active_power(speech) / np.mean(noise**2))
    assert abs(snr - 10.0) < 0.5
    start, end = speech_bounds(speech)
    assert (start, end) == (0.25, 0.75)
