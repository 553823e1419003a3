"""Audio in: WAV files, in-process streams and the microphone; endpointing; noise for tests.

Samples are 16-bit mono at 16 kHz everywhere (what the recogniser's acoustic model wants);
a WAV at another rate is resampled on reading. Times are seconds of stream audio.
"""

from __future__ import annotations

import math
import queue
import time
import wave
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comanip.errors import ComanipError, MissingDependencyError

SAMPLE_RATE = 16000
Samples = NDArray[np.int16]

# A quiet room through a desk microphone is about -60..-50 dBFS; digital silence is not
# realistic input (the recogniser's noise estimate and CMN go wrong on it).
ROOM_FLOOR_DBFS = -55.0
_FULL_SCALE = 32768.0


class SpeechError(ComanipError):
    """Base of the speech package's errors."""


class AudioError(SpeechError, ValueError):
    """Audio that cannot be used: an unreadable WAV, a wrong shape or sample format."""


class AudioDeviceError(SpeechError, RuntimeError):
    """No sound device (microphone or speaker) or no PortAudio library."""


# --- conversions and files ---------------------------------------------------------------


def to_int16(x: ArrayLike) -> Samples:
    """Float or int samples (int16 scale) to int16, clipped instead of wrapped."""
    arr = np.asarray(x)
    if arr.ndim != 1:
        raise AudioError(f"audio must be mono (1-D), got shape {arr.shape}")
    if arr.dtype == np.int16:
        return arr
    return np.clip(np.rint(arr), -32768, 32767).astype(np.int16)


def resample(x: ArrayLike, rate: int, to_rate: int = SAMPLE_RATE) -> Samples:
    """Resample int16-scale audio with a polyphase filter."""
    from scipy.signal import resample_poly

    arr = np.asarray(x, dtype=np.float64)
    if rate == to_rate:
        return to_int16(arr)
    g = math.gcd(rate, to_rate)
    return to_int16(resample_poly(arr, to_rate // g, rate // g))


def decode_wav(data: bytes | Path | str, name: str = "WAV") -> Samples:
    """A PCM WAV (file path or bytes) as 16 kHz mono int16 (channels averaged)."""
    import io

    try:
        with wave.open(io.BytesIO(data) if isinstance(data, bytes) else str(data)) as w:
            width, channels, rate = w.getsampwidth(), w.getnchannels(), w.getframerate()
            raw = w.readframes(w.getnframes())
    except (OSError, EOFError, wave.Error) as exc:
        raise AudioError(f"cannot read {name}: {exc}") from exc
    if width != 2:
        raise AudioError(f"{name} has {8 * width}-bit samples: only 16-bit PCM is supported")
    x = np.frombuffer(raw, dtype="<i2").astype(np.float64).reshape(-1, channels).mean(axis=1)
    return resample(x, rate)


def read_wav(path: str | Path) -> Samples:
    """A 16-bit PCM WAV file as 16 kHz mono int16."""
    return decode_wav(Path(path), str(path))


def write_wav(path: str | Path, samples: ArrayLike, rate: int = SAMPLE_RATE) -> Path:
    """Write mono int16 samples as a PCM WAV file."""
    p = Path(path)
    with wave.open(str(p), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(to_int16(samples).astype("<i2").tobytes())
    return p


# --- levels and noise ------------------------------------------------------------------


def frame_powers(samples: ArrayLike, rate: int = SAMPLE_RATE) -> NDArray[np.float64]:
    """Mean power of each whole 10 ms frame [int16 units^2] (a shorter tail is left out)."""
    x = np.asarray(samples, dtype=np.float64)
    n = rate // 100
    return (x[: len(x) // n * n].reshape(-1, n) ** 2).mean(axis=1)


def active_power(samples: ArrayLike, rate: int = SAMPLE_RATE, range_db: float = 35.0) -> float:
    """Mean power of the active speech [int16 units^2]: 10 ms frames within range_db of the
    loudest (pauses do not count, as in an active speech level)."""
    x = np.asarray(samples, dtype=np.float64)
    power = frame_powers(x, rate) if len(x) >= rate // 100 else (x**2).mean(keepdims=True)
    if power.size == 0 or power.max() <= 0.0:
        return 0.0
    return float(power[power >= power.max() * 10 ** (-range_db / 10)].mean())


def speech_bounds(samples: ArrayLike, rate: int = SAMPLE_RATE, range_db: float = 35.0
                  ) -> tuple[float, float]:
    """First and last instant [s] of sound within range_db of the loudest 10 ms frame."""
    n = rate // 100
    power = frame_powers(samples, rate)
    if power.size == 0 or power.max() <= 0.0:
        return 0.0, 0.0
    loud = np.flatnonzero(power >= power.max() * 10 ** (-range_db / 10))
    return float(loud[0] * n / rate), float((loud[-1] + 1) * n / rate)


def pink_noise(n: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """n samples of unit-RMS pink (1/f) noise: the spectrum of rooms, fans and machines."""
    spectrum = np.fft.rfft(rng.standard_normal(max(n, 2)))
    f = np.arange(spectrum.size, dtype=np.float64)
    f[0] = 1.0
    x = np.fft.irfft(spectrum / np.sqrt(f), max(n, 2))[:n]
    return x / (float(np.std(x)) or 1.0)


def noise_floor(n: int, rng: np.random.Generator, level_dbfs: float = ROOM_FLOOR_DBFS
                ) -> NDArray[np.float64]:
    """A realistic microphone noise floor (pink) at level_dbfs RMS."""
    return pink_noise(n, rng) * _FULL_SCALE * 10 ** (level_dbfs / 20)


def in_room(speech: ArrayLike, rng: np.random.Generator, snr_db: float | None = None,
            lead_s: float = 0.3, tail_s: float = 0.4,
            floor_dbfs: float = ROOM_FLOOR_DBFS) -> Samples:
    """Speech as a microphone would hear it: padded, over a noise floor, and with pink noise
    at snr_db below the speech's active level when given."""
    x = np.asarray(speech, dtype=np.float64)
    lead, tail = round(lead_s * SAMPLE_RATE), round(tail_s * SAMPLE_RATE)
    out = np.concatenate([np.zeros(lead), x, np.zeros(tail)])
    out += noise_floor(out.size, rng, floor_dbfs)
    if snr_db is not None:
        out += pink_noise(out.size, rng) * math.sqrt(active_power(x) / 10 ** (snr_db / 10))
    return to_int16(out)


# --- sources -----------------------------------------------------------------------------


class AudioSource(Protocol):
    """Blocks of 16 kHz mono int16 audio, in order, until the source ends."""

    def blocks(self) -> Iterator[Samples]:
        """Yield blocks as they become available."""
        ...


class ArraySource:
    """Audio already in memory (a WAV's samples, a synthesised clip) in fixed blocks;
    `realtime`: each block when a microphone would have delivered it (wall clock)."""

    def __init__(self, samples: ArrayLike, block_s: float = 0.03, realtime: bool = False
                 ) -> None:
        self.samples = to_int16(np.asarray(samples))
        self.block = max(1, round(block_s * SAMPLE_RATE))
        self.realtime = realtime

    def blocks(self) -> Iterator[Samples]:
        """Yield the samples in blocks of block_s."""
        start = time.monotonic()
        for i in range(0, self.samples.size, self.block):
            if self.realtime:
                time.sleep(max(0.0, start + (i + self.block) / SAMPLE_RATE - time.monotonic()))
            yield self.samples[i : i + self.block]


class StreamSource:
    """An in-process stream: producers push() audio from any thread, close() ends it."""

    def __init__(self) -> None:
        self._queue: queue.Queue[Samples | None] = queue.Queue()

    def push(self, samples: ArrayLike) -> None:
        """Append audio to the stream."""
        self._queue.put(to_int16(np.asarray(samples)))

    def close(self) -> None:
        """End the stream after what was pushed."""
        self._queue.put(None)

    def blocks(self) -> Iterator[Samples]:
        """Yield pushed audio until close()."""
        while (block := self._queue.get()) is not None:
            yield block


def sounddevice_module() -> Any:
    """The sounddevice module, or an error that says what to install."""
    try:
        import sounddevice
    except ModuleNotFoundError as exc:
        raise MissingDependencyError(
            "sounddevice is not installed: pip install 'comanip[speech]'") from exc
    except OSError as exc:  # the module imports but PortAudio itself is missing
        raise AudioDeviceError(
            f"PortAudio is not available ({exc}): install Debian's libportaudio2") from exc
    return sounddevice


class MicrophoneSource:
    """The default (or a named) input device through PortAudio."""

    def __init__(self, device: int | str | None = None, block_s: float = 0.03) -> None:
        sd = sounddevice_module()
        try:
            info = sd.query_devices(device, kind="input")
        except (sd.PortAudioError, ValueError) as exc:
            raise AudioDeviceError(
                f"no microphone{f' {device!r}' if device is not None else ''} found "
                f"({exc}); devices: {describe_devices()}") from exc
        self.name = str(info["name"])
        self.device, self.block = device, max(1, round(block_s * SAMPLE_RATE))
        self._queue: queue.Queue[Samples] = queue.Queue()
        self._stream: Any = None

    def _callback(self, data: Any, frames: int, time: Any, status: Any) -> None:
        self._queue.put(np.frombuffer(bytes(data), dtype=np.int16).copy())

    def blocks(self) -> Iterator[Samples]:
        """Yield microphone blocks until close()."""
        sd = sounddevice_module()
        self._stream = sd.RawInputStream(samplerate=SAMPLE_RATE, blocksize=self.block,
                                         device=self.device, channels=1, dtype="int16",
                                         callback=self._callback)
        with self._stream:
            while self._stream.active:
                try:
                    yield self._queue.get(timeout=0.5)
                except queue.Empty:
                    continue

    def close(self) -> None:
        """Stop recording; blocks() ends."""
        if self._stream is not None:
            self._stream.stop()


def describe_devices() -> str:
    """The sound devices PortAudio sees, one line (for error messages)."""
    try:
        devices = sounddevice_module().query_devices()
    except Exception as exc:  # a listing only decorates an error message
        return f"cannot list devices ({exc})"
    names = [f"{d['index']}: {d['name']}" for d in devices]
    return ", ".join(names) or "none"


# --- endpointing ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SpeechChunk:
    """Audio of an open utterance, as it arrives; the first and last of one say so."""

    samples: Samples
    first: bool
    last: bool
    start_s: float  # the utterance's start (stream time)
    end_s: float  # the endpointer's end of speech (meaningful on the last chunk)
    at_s: float  # stream time at the end of this chunk (the time of the decision)


@dataclass(frozen=True)
class Utterance:
    """One endpointed utterance (it runs on to the moment its end was decided)."""

    samples: Samples
    start_s: float
    end_s: float  # end of speech as the endpointer saw it
    closed_s: float  # stream time at which the endpointer decided the utterance was over


class UtteranceSplitter:
    """Splits a continuous stream into utterances with pocketsphinx's endpointer.

    vad_mode=3 (the most aggressive voice activity detector) is the one that closes
    utterances in noise; the default mode never does. The endpointer decides a window
    late in both directions: speech has begun once `ratio` of the last `window_s` was
    speech, and ended once `ratio` of it was not. Its own output lags by that window, so
    chunks are cut from the input instead: a recogniser fed with them is never behind.
    Each utterance starts `preroll_s` before the detected start: the recogniser needs
    the quiet before the first word (and the weak onsets the detector misses); without
    it 73 % of a test set was recognised, with 0.3 s 85 %, as good as whole clips.
    `ratio` 0.8 (8 of the window's 10 detector frames) against pocketsphinx's 0.9: a short
    command whose weak frames suppression or noise thin out still opens an utterance
    (benchmarks/speech.py, one run: exact clean / 20 / 10 dB 84.6 / 86.2 / 68.8 % against
    85.2 / 83.7 / 64.3 %; false accepts acted on without asking 3.6 / 3.9 / 6.4 % against
    4.3 / 5.4 / 8.2 %; flite's slt at 20 dB: 22 of 24 commands against 18).
    """

    def __init__(self, window_s: float = 0.3, ratio: float = 0.8, vad_mode: int = 3,
                 preroll_s: float = 0.3) -> None:
        if not 0.0 <= preroll_s <= 0.5:
            raise AudioError(f"preroll_s must be 0..0.5 s, got {preroll_s}")
        if not 0 <= vad_mode <= 3:
            raise AudioError(f"vad_mode must be 0..3, got {vad_mode}")
        try:
            from pocketsphinx import Endpointer
        except ModuleNotFoundError as exc:
            raise MissingDependencyError(
                "pocketsphinx is not installed: pip install 'comanip[speech]'") from exc
        try:
            self._ep = Endpointer(window=window_s, ratio=ratio, vad_mode=vad_mode,
                                  sample_rate=SAMPLE_RATE)
        except ValueError as exc:
            raise AudioError(f"endpointer window_s={window_s}, ratio={ratio}: {exc}") from exc
        self.window_s, self.ratio = window_s, ratio
        self.preroll_s = preroll_s
        self.frame = self._ep.frame_bytes // 2
        self._pending = np.zeros(0, dtype=np.int16)
        self._consumed = 0  # samples given to the endpointer
        self._history: deque[tuple[int, Samples]] = deque(
            maxlen=math.ceil((window_s + preroll_s + 0.1) * SAMPLE_RATE / self.frame))
        self._start = 0.0

    @property
    def time_s(self) -> float:
        """Stream time consumed so far."""
        return self._consumed / SAMPLE_RATE

    @property
    def in_speech(self) -> bool:
        """Whether an utterance is open."""
        return bool(self._ep.in_speech)

    def feed(self, block: ArrayLike) -> list[SpeechChunk]:
        """Give audio; returns the speech chunks it released (possibly none)."""
        x = np.concatenate([self._pending, to_int16(np.asarray(block))])
        n = x.size // self.frame * self.frame
        self._pending = x[n:]
        out: list[SpeechChunk] = []
        for i in range(0, n, self.frame):
            frame = x[i : i + self.frame]
            at = self._consumed
            self._history.append((at, frame))
            self._consumed += self.frame
            was = self._ep.in_speech
            speech = self._ep.process(frame.tobytes())
            if was:
                out.append(self._chunk(frame, first=False))
            elif speech is not None:
                # Speech began a window ago: send what was heard since then.
                self._start = float(self._ep.speech_start)
                since = round((self._start - self.preroll_s) * SAMPLE_RATE)
                audio = np.concatenate([f for s, f in self._history if s + f.size > since])
                out.append(self._chunk(audio, first=True))
        return out

    def close(self) -> list[SpeechChunk]:
        """End of stream: closes an open utterance with what is left."""
        if not self._ep.in_speech:
            return []
        rest, self._pending = self._pending, np.zeros(0, dtype=np.int16)
        self._consumed += rest.size
        return [SpeechChunk(rest, False, True, self._start, self.time_s, self.time_s)]

    def _chunk(self, audio: Samples, first: bool) -> SpeechChunk:
        last = not self._ep.in_speech
        return SpeechChunk(audio, first, last, self._start,
                           float(self._ep.speech_end) if last else self.time_s, self.time_s)

    def utterances(self, blocks: Iterable[Samples]) -> Iterator[Utterance]:
        """Whole utterances of a stream (for files and tests)."""
        parts: list[Samples] = []

        def chunks() -> Iterator[SpeechChunk]:
            for block in blocks:
                yield from self.feed(block)
            yield from self.close()

        for chunk in chunks():
            parts.append(chunk.samples)
            if chunk.last:
                yield Utterance(np.concatenate(parts), chunk.start_s, chunk.end_s, chunk.at_s)
                parts = []
