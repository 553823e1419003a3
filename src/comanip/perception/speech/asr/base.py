"""What a recogniser makes of an utterance, the protocol every recogniser follows, and the
check of a hypothesis against the command language that they share."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from comanip.language.commands import Command
from comanip.perception.speech.audio import SAMPLE_RATE, Samples, to_int16
from comanip.perception.speech.grammar import Meaning, interpret

# The confirmation bar: the gate asks a motion command heard with less confidence back
# (GateConfig.confirm_below); from it the pipeline acts on a whole command before the
# endpointer closes, and the verified recogniser trusts pocketsphinx without whisper.
CONFIRM_BELOW = 0.8

@dataclass(frozen=True)
class Recognition:
    """What a recogniser made of one utterance."""

    text: str  # the hypothesis ("" when nothing was heard)
    command: Command | None  # None when rejected or when the text is an answer
    confidence: float  # 0..1
    rejected: bool
    latency_ms: float  # end of audio -> this result [ms, wall clock]
    reason: str = ""  # why it was rejected
    answer: bool | None = None  # yes/no to a confirmation question
    wake: bool = False  # began with the wake word
    audio_s: float = 0.0  # length of the utterance [s]
    decode_ms: float = 0.0  # all the recogniser's work on the utterance [ms, wall clock]
    # The utterance's speech over the stream's noise floor [dB], where a SpeechPipeline
    # heard it (None: not known, as for a single clip)
    snr_db: float | None = None
    # What the recogniser's confidence was computed from (name, value), for calibration
    features: tuple[tuple[str, float], ...] = ()

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict: text, command (dict or None), confidence, rejected, latency_ms..."""
        return {
            "text": self.text,
            "command": self.command.to_json() if self.command is not None else None,
            "confidence": round(self.confidence, 3),
            "rejected": self.rejected,
            "latency_ms": round(self.latency_ms, 1),
            "reason": self.reason,
            "answer": self.answer,
            "audio_s": round(self.audio_s, 3),
            "decode_ms": round(self.decode_ms, 1),
            "snr_db": (round(self.snr_db, 1) if self.snr_db is not None
                       and math.isfinite(self.snr_db) else None),
            "features": {k: round(v, 3) for k, v in self.features},
        }


class Recogniser(Protocol):
    """Streaming recognition of one utterance at a time."""

    name: str

    def start(self) -> None:
        """Begin an utterance."""
        ...

    def feed(self, samples: Samples) -> None:
        """Audio of the open utterance, as it arrives (16 kHz int16)."""
        ...

    def peek(self) -> Recognition | None:
        """The best whole hypothesis so far, or None where the backend cannot tell yet."""
        ...

    def finish(self) -> Recognition:
        """End the utterance and judge it."""
        ...


def recognise(recogniser: Recogniser, samples: ArrayLike, block_s: float = 0.03) -> Recognition:
    """One utterance fed in blocks as if it streamed; latency_ms counts from its last sample."""
    x = to_int16(np.asarray(samples))
    block = max(1, round(block_s * SAMPLE_RATE))
    recogniser.start()
    for i in range(0, x.size, block):
        recogniser.feed(x[i : i + block])
    return recogniser.finish()


def judge(text: str, confidence: float, threshold: float, audio_s: float,
           meaning: Meaning | None = None) -> Recognition:
    """A hypothesis checked against the language (its meaning, where already interpreted)
    and the confidence threshold."""
    if not text:
        return Recognition("", None, confidence, True, 0.0, "heard nothing", audio_s=audio_s)
    meaning = meaning if meaning is not None else interpret(text)
    reason = ""
    if meaning.command is None and meaning.answer is None:
        reason = f"not a command: {meaning.error}"
    elif confidence < threshold:
        reason = f"not sure enough: confidence {confidence:.2f} < {threshold:.2f}"
    return Recognition(text, None if reason else meaning.command, confidence, bool(reason), 0.0,
                       reason, None if reason else meaning.answer, meaning.wake, audio_s)


def with_times(rec: Recognition, latency_ms: float, decode_ms: float) -> Recognition:
    """rec with the wall-clock latency and decoding time of the recogniser that made it."""
    return replace(rec, latency_ms=latency_ms, decode_ms=decode_ms)


class WholeUtterance:
    """The start/feed/peek half of a Recogniser that decodes whole utterances: it only
    collects the audio until finish()."""

    _parts: list[Samples]

    def start(self) -> None:
        """Begin an utterance."""
        self._parts = []

    def feed(self, samples: Samples) -> None:
        """Collect audio."""
        self._parts.append(to_int16(np.asarray(samples)))

    def peek(self) -> Recognition | None:
        """Nothing before the end."""
        return None

    def collected(self) -> Samples:
        """The open utterance's audio so far."""
        return np.concatenate(self._parts) if self._parts else np.zeros(0, dtype=np.int16)

