"""Noise suppression in front of the endpointer and the recogniser, where there is noise.

WebRTC's noise suppressor (the `webrtc-noise-gain` wheel: Home Assistant's binding of
PulseAudio's webrtc-audio-processing, as voice assistants use it in front of their
recognisers) works on 10 ms frames of 16 kHz int16 audio and learns the noise as it goes,
so one suppressor belongs to one continuous stream. Two things keep it from costing what
it gains:
- What it takes out of the pauses leaves them close to digital silence, which the
  recogniser's noise estimate and cepstral mean handle badly (clean speech: 84 -> 71 %
  exact on four espeak-ng voices), so a quiet room's floor is added back (comfort noise,
  as telephony does).
- In a quiet room it has nothing to take out, and a suppressor that has not yet learned
  the room still colours the first words; so it is heard only while the stream's noise
  floor (the quietest 100 ms of the last 3 s) is above `engage_above_dbfs`. It runs all the
  time, so it has learned the noise when it is engaged.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from comanip.errors import ConfigError, MissingDependencyError
from comanip.perception.speech.audio import ROOM_FLOOR_DBFS, Samples, noise_floor, to_int16

FRAME = 160  # 10 ms at 16 kHz: the suppressor's frame
_FULL_SCALE_POWER = 32768.0**2


@dataclass(frozen=True)
class SuppressorConfig:
    """How hard noise is suppressed, when, and the floor put back under it."""

    # WebRTC's levels 1-4 (low, moderate, high, very high; 0 turns suppression off).
    # Measured on benchmarks/speech.py's voices (38 commands each, exact clean / 20 / 10 dB,
    # with the floor, always engaged, one stream per condition): 2 gave 84 / 91 / 83 % on
    # four espeak-ng voices (none: 84 / 92 / 79) and 83 / 80 / 43 % on en-us+f4 and flite's
    # slt and rms (none: 83 / 66 / 23); 3 gave 82 / 86 / 81 and 83 / 82 / 48 %.
    level: int = 2
    floor_dbfs: float | None = ROOM_FLOOR_DBFS  # comfort noise; None: none
    # Measured floors: a quiet room at -55 dBFS reads -58; pink noise 20 dB under speech at
    # a normal level (-14..-22 dBFS active, espeak-ng and flite) reads -37..-45. None:
    # always engaged.
    engage_above_dbfs: float | None = -50.0
    floor_window_s: float = 3.0  # the noise floor is the quietest 100 ms of this long

    def __post_init__(self) -> None:
        if self.level not in (0, 1, 2, 3, 4):
            raise ConfigError(f"noise suppression `level` must be 0-4, got {self.level}")
        for name in ("floor_dbfs", "engage_above_dbfs"):
            value = getattr(self, name)
            if value is not None and not -90.0 <= value <= 0.0:
                raise ConfigError(f"noise suppression `{name}` must be in [-90, 0] dBFS, "
                                  f"got {value}")
        if not 0.2 <= self.floor_window_s <= 60.0:
            raise ConfigError(f"noise suppression `floor_window_s` must be in [0.2, 60] s, "
                              f"got {self.floor_window_s}")


class NoiseSuppressor:
    """One stream's noise suppressor: audio in, the same amount of audio out (cleaner where
    the stream is noisy), less the last incomplete 10 ms frame, which waits for the next
    block (blocks of whole 10 ms frames, like a microphone's, pass without delay)."""

    def __init__(self, config: SuppressorConfig | None = None, seed: int = 0) -> None:
        self.cfg = cfg = config or SuppressorConfig()
        try:
            from webrtc_noise_gain import AudioProcessor
        except ModuleNotFoundError as exc:
            raise MissingDependencyError(
                "noise suppression needs webrtc-noise-gain: pip install 'comanip[speech]' "
                "(or turn it off: --noise-suppression 0)") from exc
        self._processor = AudioProcessor(0, cfg.level)  # no automatic gain
        self._rng = np.random.default_rng(seed)
        self._rest = np.zeros(0, dtype=np.int16)
        self._recent: deque[float] = deque(maxlen=10)  # the last 100 ms of frame powers
        self._smoothed: deque[float] = deque(maxlen=round(cfg.floor_window_s * 100))
        self._engage = (0.0 if cfg.engage_above_dbfs is None
                        else _FULL_SCALE_POWER * 10 ** (cfg.engage_above_dbfs / 10))
        self.engaged_s = 0.0  # audio heard through the suppressor so far [s]

    @property
    def floor_dbfs(self) -> float:
        """The stream's noise floor now [dBFS] (-inf before any audio)."""
        floor = min(self._smoothed, default=0.0)
        return 10 * np.log10(floor / _FULL_SCALE_POWER) if floor > 0.0 else -np.inf

    def process(self, block: ArrayLike) -> Samples:
        """The next block of the stream, with its noise suppressed where the stream is noisy."""
        x = np.concatenate([self._rest, to_int16(np.asarray(block))])
        n = x.size // FRAME * FRAME
        self._rest = x[n:]
        if self.cfg.level == 0 or n == 0:
            return x[:n]
        out = np.empty(n)
        for i in range(0, n, FRAME):
            frame = x[i : i + FRAME]
            clean = np.frombuffer(self._processor.Process10ms(frame.tobytes()).audio,
                                  dtype=np.int16)
            self._recent.append(float(np.mean(frame.astype(np.float64) ** 2)))
            self._smoothed.append(sum(self._recent) / len(self._recent))
            if min(self._smoothed) > self._engage:
                out[i : i + FRAME] = clean
                if self.cfg.floor_dbfs is not None:
                    out[i : i + FRAME] += noise_floor(FRAME, self._rng, self.cfg.floor_dbfs)
                self.engaged_s += FRAME / 16000
            else:
                out[i : i + FRAME] = frame
        return to_int16(out)

    def flush(self) -> Samples:
        """The end of the stream: the incomplete frame, padded with quiet to a whole one."""
        n = self._rest.size
        if not n:
            return self._rest
        self._rest = np.concatenate([self._rest, np.zeros(FRAME - n, dtype=np.int16)])
        return self.process(np.zeros(0, dtype=np.int16))[:n]

    def clip(self, samples: ArrayLike) -> Samples:
        """A whole recording through the suppressor, its end flushed (the suppressor goes on
        learning the noise into the next one)."""
        return np.concatenate([self.process(samples), self.flush()])


def suppressor_at(level: int) -> NoiseSuppressor | None:
    """A suppressor at a level with the default settings; None for level 0 (off)."""
    return NoiseSuppressor(SuppressorConfig(level)) if level else None
