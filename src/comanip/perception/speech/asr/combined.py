"""pocketsphinx for the fast path, constrained Moonshine for the command (`pocketsphinx+moonshine`).

pocketsphinx decodes while the person speaks, so a "stop" it is sure of is acted on from its
early look (`peek`) and from its final reading without waiting for Moonshine. Every other utterance
is decided by Moonshine's reading (the more accurate of the two); pocketsphinx's reading
is evidence about it: the confidence is a logistic model of Moonshine's score and deficit,
pocketsphinx's log-odds and whether the two readings mean the same (`agree`), fitted on the
calibration corpus.

Where pocketsphinx's early look is a whole command that nothing in the language continues
("open the gripper", not "move up"), Moonshine hears the utterance then, in the pause,
rather than after the endpointer's window: the pipeline may act on that reading at once,
and `finish` reuses it while no more than the pause's audio has come since.
"""

from __future__ import annotations

from dataclasses import replace

from comanip.language.commands import StopCommand
from comanip.language.parser import can_continue
from comanip.perception.speech.asr.base import CONFIRM_BELOW, Recognition, judge
from comanip.perception.speech.asr.calibration import Logistic
from comanip.perception.speech.asr.moonshine import MoonshineRecogniser
from comanip.perception.speech.asr.sphinx import PocketsphinxRecogniser
from comanip.perception.speech.audio import SAMPLE_RATE, Samples
from comanip.perception.speech.grammar import interpret

# An early reading stands for the utterance while no more audio than this came after it:
# the endpointer's window of quiet (0.3 s) less the pause that led to the early look.
REUSE_S = 0.3
# Fitted by `benchmarks/speech_confidence.py --quick` (390 clips of 5 calibration voices);
# pocketsphinx's own log-odds added nothing beside `agree` there.
COMBINED_CALIBRATION = Logistic(
    (("ms_log_cost", -0.9391), ("ms_log_deficit", -2.5389), ("agree", 4.8266)), 6.4108)


def _means(rec: Recognition) -> tuple[object, object] | None:
    """A reading's command and answer, whether or not it was sure of them."""
    if not rec.text:
        return None
    m = interpret(rec.text)
    return None if m.command is None and m.answer is None else (m.command, m.answer)


def _is_stop(rec: Recognition | None) -> bool:
    """A "stop" pocketsphinx is sure of (below the gate's bar, Moonshine decides: a real
    recording of "activated" was pocketsphinx's "stop moving" at 0.52)."""
    return (rec is not None and not rec.rejected and isinstance(rec.command, StopCommand)
            and rec.confidence >= CONFIRM_BELOW)


class CombinedRecogniser:
    """pocketsphinx's "stop" at once; everything else as Moonshine hears it."""

    name = "pocketsphinx+moonshine"

    def __init__(self, fast: PocketsphinxRecogniser, accurate: MoonshineRecogniser,
                 calibration: Logistic = COMBINED_CALIBRATION,
                 reject_below: float | None = None) -> None:
        self.fast, self.accurate, self.calibration = fast, accurate, calibration
        self.reject_below = (accurate.cfg.reject_below if reject_below is None
                             else reject_below)
        self._samples = 0  # of the open utterance
        # Moonshine's early reading: (samples it heard, the judged reading)
        self._early: tuple[int, Recognition] | None = None
        self._reuse = round(REUSE_S * SAMPLE_RATE)

    def start(self) -> None:
        """Begin an utterance in both."""
        self.fast.start()
        self.accurate.start()
        self._samples, self._early = 0, None

    def feed(self, samples: Samples) -> None:
        """Audio to both (Moonshine only collects it)."""
        self.fast.feed(samples)
        self.accurate.feed(samples)
        self._samples += len(samples)

    def peek(self) -> Recognition | None:
        """pocketsphinx's early reading where it is a "stop"; where it is a whole command
        nothing continues, both readings judged as one (Moonshine heard once a pause)."""
        early = self.fast.peek()
        if early is None or _is_stop(early):
            return early
        if self._early is not None and self._samples - self._early[0] <= self._reuse:
            return self._early[1]
        meaning = _means(early)
        if meaning is None or meaning[0] is None or can_continue(early.text):
            return None
        second = self.accurate.hear(self.accurate.collected())
        self._early = (self._samples, self._judge(early, second))
        return self._early[1]

    def finish(self) -> Recognition:
        """pocketsphinx's "stop", or Moonshine's reading with the calibrated confidence."""
        first = self.fast.finish()
        if _is_stop(first):
            self.accurate.start()  # drop the collected audio
            return first
        if self._early is not None and self._samples - self._early[0] <= self._reuse:
            self.accurate.start()
            return replace(self._early[1], latency_ms=first.latency_ms,
                           decode_ms=first.decode_ms + self._early[1].decode_ms)
        return self._judge(first, self.accurate.finish())

    def _judge(self, first: Recognition, second: Recognition) -> Recognition:
        """Moonshine's reading with the confidence of both readings' features."""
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
