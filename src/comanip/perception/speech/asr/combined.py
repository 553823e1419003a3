"""pocketsphinx for the fast path, constrained Moonshine for the command (`pocketsphinx+moonshine`).

pocketsphinx decodes while the person speaks, so "stop" is acted on from its early look
(`peek`) and from its final reading without waiting for Moonshine. Every other utterance
is decided by Moonshine's reading (the more accurate of the two); pocketsphinx's reading
is evidence about it: the confidence is a logistic model of Moonshine's score and deficit,
pocketsphinx's log-odds and whether the two readings mean the same (`agree`), fitted on the
calibration corpus.
"""

from __future__ import annotations

from dataclasses import replace

from comanip.language.commands import StopCommand
from comanip.perception.speech.asr.base import Recognition, judge
from comanip.perception.speech.asr.calibration import Logistic
from comanip.perception.speech.asr.moonshine import MoonshineRecogniser
from comanip.perception.speech.asr.sphinx import PocketsphinxRecogniser
from comanip.perception.speech.audio import Samples
from comanip.perception.speech.grammar import interpret

# Fitted by benchmarks/speech_calibration.py --calibrate (placeholder until then)
COMBINED_CALIBRATION = Logistic(
    (("ms_score", 1.0), ("ms_deficit", 0.0), ("ps_logit", 0.0), ("agree", 2.0)), 3.0)


def _means(rec: Recognition) -> tuple[object, object] | None:
    """A reading's command and answer, whether or not it was sure of them."""
    if not rec.text:
        return None
    m = interpret(rec.text)
    return None if m.command is None and m.answer is None else (m.command, m.answer)


def _is_stop(rec: Recognition | None) -> bool:
    return rec is not None and not rec.rejected and isinstance(rec.command, StopCommand)


class CombinedRecogniser:
    """pocketsphinx's "stop" at once; everything else as Moonshine hears it."""

    name = "pocketsphinx+moonshine"

    def __init__(self, fast: PocketsphinxRecogniser, accurate: MoonshineRecogniser,
                 calibration: Logistic = COMBINED_CALIBRATION,
                 reject_below: float | None = None) -> None:
        self.fast, self.accurate, self.calibration = fast, accurate, calibration
        self.reject_below = (accurate.cfg.reject_below if reject_below is None
                             else reject_below)

    def start(self) -> None:
        """Begin an utterance in both."""
        self.fast.start()
        self.accurate.start()

    def feed(self, samples: Samples) -> None:
        """Audio to both (Moonshine only collects it)."""
        self.fast.feed(samples)
        self.accurate.feed(samples)

    def peek(self) -> Recognition | None:
        """pocketsphinx's early reading where it is a "stop"; nothing else is decided early."""
        early = self.fast.peek()
        return early if _is_stop(early) else None

    def finish(self) -> Recognition:
        """pocketsphinx's "stop", or Moonshine's reading with the calibrated confidence."""
        first = self.fast.finish()
        if _is_stop(first):
            self.accurate.start()  # drop the collected audio
            return first
        second = self.accurate.finish()
        theirs = _means(second)
        agree = float(theirs is not None and theirs == _means(first))
        features = dict(second.features) | dict(first.features) | {"agree": agree}
        out = second
        if second.text:
            out = judge(second.text, self.calibration(features), self.reject_below,
                        second.audio_s)
        return replace(out, features=tuple(features.items()),
                       latency_ms=first.latency_ms + second.latency_ms,
                       decode_ms=first.decode_ms + second.decode_ms)
