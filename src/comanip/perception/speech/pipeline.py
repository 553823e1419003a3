"""Audio stream -> endpointer -> streaming recogniser -> what was heard, and when.

The recogniser is fed while the person speaks, so when the endpointer closes an utterance
only the end of decoding is left. "stop" does not wait for the endpointer: once the voice
activity detector has heard `early_stop_s` of quiet and the best whole sentence so far is
a confident "stop", it is reported at once (a wrong stop is safe; a late one is not).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from comanip.coordinator.commands import StopCommand
from comanip.perception.speech.asr import Recogniser, Recognition
from comanip.perception.speech.audio import (
    SAMPLE_RATE,
    Samples,
    SpeechChunk,
    UtteranceSplitter,
)


@dataclass(frozen=True)
class Heard:
    """One recognition with its place in the stream [s of stream audio]."""

    recognition: Recognition
    start_s: float  # the utterance began
    end_s: float  # speech ended, as the voice activity detector saw it
    decided_s: float  # the recogniser was asked (the endpointer closed, or early stop)
    early: bool = False  # a "stop" reported before the endpointer closed

    @property
    def ready_s(self) -> float:
        """Stream time at which the result exists: the decision plus the recogniser's work."""
        return self.decided_s + self.recognition.latency_ms / 1000


class SpeechPipeline:
    """Endpointing and recognition of one continuous stream."""

    # Quiet [s] after which a "stop" is acted on before the endpointer: two detector frames.
    # (0.12 s: 118 ms median to the robot slowing; 0.06 s: 58 ms, with no stray early stop
    # and the same accuracy on benchmarks/speech.py --quick.)
    EARLY_STOP_S = 0.06

    def __init__(self, recogniser: Recogniser, splitter: UtteranceSplitter | None = None,
                 early_stop_s: float | None = EARLY_STOP_S) -> None:
        from pocketsphinx import Vad

        self.recogniser = recogniser
        self.splitter = splitter or UtteranceSplitter()
        self.early_stop_s = early_stop_s
        self._vad = Vad(Vad.STRICT, SAMPLE_RATE, self.splitter.frame / SAMPLE_RATE)
        self._quiet = 0  # frames of non-speech at the end of the open utterance
        self._stopped = False  # "stop" already reported for the open utterance

    def feed(self, block: ArrayLike) -> list[Heard]:
        """Audio in; what was heard in it out."""
        return [h for chunk in self.splitter.feed(block) if (h := self._on(chunk))]

    def close(self) -> list[Heard]:
        """End of stream."""
        return [h for chunk in self.splitter.close() if (h := self._on(chunk))]

    def run(self, blocks: Iterable[Samples]) -> Iterator[Heard]:
        """Everything heard in a stream."""
        for block in blocks:
            yield from self.feed(block)
        yield from self.close()

    def _on(self, chunk: SpeechChunk) -> Heard | None:
        if chunk.first:
            self.recogniser.start()
            self._quiet, self._stopped = 0, False
        self.recogniser.feed(chunk.samples)
        if chunk.last:
            rec = self.recogniser.finish()
            if self._stopped and isinstance(rec.command, StopCommand):
                return None  # already acted on
            return Heard(rec, chunk.start_s, chunk.end_s, chunk.at_s)
        if self.early_stop_s is None or self._stopped or chunk.first:
            return None
        speech = self._vad.is_speech(np.asarray(chunk.samples, dtype=np.int16).tobytes())
        self._quiet = 0 if speech else self._quiet + 1
        quiet_s = self._quiet * self.splitter.frame / SAMPLE_RATE
        if self._quiet != round(self.early_stop_s * SAMPLE_RATE / self.splitter.frame):
            return None  # look once per pause, when it reaches early_stop_s
        partial = self.recogniser.peek()
        if partial is None or partial.rejected or not isinstance(partial.command, StopCommand):
            return None
        self._stopped = True
        return Heard(partial, chunk.start_s, chunk.at_s - quiet_s, chunk.at_s, early=True)
