"""pocketsphinx with the command grammar, its confidence from a phone loop.

A grammar search maps any speech onto some sentence of the grammar, so every hypothesis is
checked twice: it must be a whole sentence of the language (partial paths such as "move
four" occur), and it must explain the audio nearly as well as a free phone loop does. The
second check is the confidence: the grammar path's log-likelihood minus the phone loop's,
per frame of speech, less a share of how well this speaker fits the model (the mean over
what the session accepted, `speaker`), through a logistic; out-of-grammar speech fits the
phone loop far better than any command. Words laid over noise (no voice in their span, or
phones far longer than anyone speaks) score 0. Each utterance is decoded at every
frequency warp of the config; the session's speaker picks the one it is judged at.

Audio is fed while it arrives (`feed`), so at the end of speech only the last frames and
the comparison remain: `latency_ms` is that remainder, measured on the wall clock.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from comanip.errors import MissingDependencyError
from comanip.perception.speech.asr.base import Recognition, judge, with_times
from comanip.perception.speech.asr.dither import Dither
from comanip.perception.speech.asr.speaker import SpeakerModel
from comanip.perception.speech.asr.sphinx_config import PocketsphinxConfig
from comanip.perception.speech.audio import SAMPLE_RATE, Samples, SpeechError, to_int16
from comanip.perception.speech.grammar import (
    PRONUNCIATIONS,
    grammar_words,
    interpret,
    missing_words,
    speech_jsgf,
)

_DEFAULT_WIP = 0.65  # pocketsphinx's word insertion penalty, under which confidence was set


def _logit(p: float) -> float:
    """The log-odds of a confidence, bounded (a confidence of 0 or 1 is a bound, not a fact)."""
    p = min(max(p, 1e-6), 1.0 - 1e-6)
    return math.log(p / (1.0 - p))


def _pocketsphinx() -> Any:
    try:
        import pocketsphinx
    except ModuleNotFoundError as exc:
        raise MissingDependencyError(
            "pocketsphinx is not installed: pip install 'comanip[speech]'") from exc
    return pocketsphinx


class _Pass:
    """The grammar search and the phone loop at one frequency warp."""

    def __init__(self, ps: Any, cfg: PocketsphinxConfig, root: Path, warp: float) -> None:
        common: dict[str, Any] = dict(
            hmm=str(root / "en-us"), dict=str(root / "cmudict-en-us.dict"), lm=None,
            samprate=SAMPLE_RATE, loglevel="FATAL", bestpath=False, cmninit=cfg.cmn_init)
        # Always explicit, 1.0 too: pocketsphinx keeps the last warp in a process-wide
        # static and skips a string equal to it, so a decoder without one, made in between,
        # would leave the next decoder at that warp unwarped.
        common.update(warp_type="inverse_linear", warp_params=f"{warp:g}")
        self.warp = warp
        try:
            self.grammar = ps.Decoder(beam=cfg.beam, pbeam=cfg.beam, wbeam=cfg.word_beam,
                                      wip=cfg.word_insertion_penalty, **common)
            self.phones = ps.Decoder(allphone=str(root / "en-us-phone.lm.bin"), **common)
        except (RuntimeError, ValueError) as exc:
            raise SpeechError(f"cannot load the pocketsphinx model from {root}: {exc}") from exc
        jsgf = speech_jsgf()
        unknown = missing_words(grammar_words(jsgf), self.grammar.lookup_word)
        if unknown:
            raise SpeechError(f"words of the grammar missing from the dictionary: {unknown}")
        for word, phones in PRONUNCIATIONS:
            self.grammar.add_word(word, phones, False)
        self.grammar.add_jsgf_string("commands", jsgf)
        self.grammar.activate_search("commands")
        self.cmn = (self.grammar.get_cmn(), self.phones.get_cmn())

    def reset(self) -> None:
        self.grammar.set_cmn(self.cmn[0])
        self.phones.set_cmn(self.cmn[1])

    def start(self, was_open: bool) -> None:
        if was_open:
            self.end()
        self.grammar.start_utt()
        self.phones.start_utt()

    def feed(self, data: bytes) -> None:
        self.grammar.process_raw(data)
        self.phones.process_raw(data)

    def end(self) -> None:
        self.grammar.end_utt()
        self.phones.end_utt()


class PocketsphinxRecogniser:
    """pocketsphinx with the command grammar, plus a phone-loop pass for the confidence,
    at each of the config's frequency warps; the session's speaker picks the warp."""

    name = "pocketsphinx"

    def __init__(self, config: PocketsphinxConfig | None = None) -> None:
        ps = _pocketsphinx()
        self.cfg = cfg = config or PocketsphinxConfig()
        root = Path(cfg.model_dir) if cfg.model_dir else Path(ps.get_model_path()) / "en-us"
        self._passes = [_Pass(ps, cfg, root, w) for w in cfg.frequency_warps]
        self._lw = float(self._passes[0].grammar.config["lw"])
        self.speaker = SpeakerModel(cfg)
        self._vad = ps.Vad(ps.Vad.STRICT, SAMPLE_RATE, 0.03)
        self._vad_frame = self._vad.frame_bytes // 2
        self._voiced: list[bool] = []  # per 30 ms frame of the utterance
        self._voiced_power = 0.0  # summed over the utterance's voiced frames [int16^2]
        self._dither = Dither(cfg.dither_below_speech_db)
        self._rest = np.zeros(0, dtype=np.int16)
        self._samples = 0
        self._work_s = 0.0
        self._open = False
        # The pass the last utterance was judged at, its confidence, and its llr where it is a
        # whole sentence of the language (else None), while the others' ends and the
        # session's learning from it wait for the next utterance (see finish).
        self._unsettled: tuple[_Pass, float, float | None] | None = None

    def _heard_at(self) -> _Pass:
        """The pass at the warp the speaker is heard at now (ties: the first of the config's)."""
        return self._passes[self.speaker.best_warp]

    @property
    def warp(self) -> float:
        """The frequency warp the speaker is heard at now."""
        self._settle()
        return self._heard_at().warp

    def reset(self) -> None:
        """Forget what was learned about the channel (cepstral mean), the speaker (warp) and
        their level (dither). Not all of pocketsphinx's own state goes: a clip after a reset
        may score a little differently from a fresh recogniser's (0.49 against 0.52), so
        runs that must repeat exactly take a new recogniser."""
        self._settle()
        for p in self._passes:
            p.reset()
        self.speaker.reset()
        self._dither.reset()

    @property
    def speech_dbfs(self) -> float:
        """The session's speech level as the dither is set from it [dBFS]."""
        self._settle()
        return self.speaker.speech_db

    def start(self) -> None:
        """Begin an utterance."""
        self._settle()
        for p in self._passes:
            p.start(self._open)
        self._samples, self._work_s, self._open = 0, 0.0, True
        self._voiced, self._rest, self._voiced_power = [], np.zeros(0, dtype=np.int16), 0.0

    def feed(self, samples: Samples) -> None:
        """Decode audio of the open utterance as it arrives."""
        t0 = time.perf_counter()
        x = to_int16(np.asarray(samples))
        if not x.size:
            return
        data = self._dither(x, self.speaker.speech_db).tobytes()
        for p in self._passes:
            p.feed(data)
        self._samples += x.size
        x = np.concatenate([self._rest, x])
        n = x.size // self._vad_frame * self._vad_frame
        for f in x[:n].reshape(-1, self._vad_frame):
            voiced = self._vad.is_speech(f.tobytes())
            self._voiced.append(voiced)
            if voiced:
                self._voiced_power += float(np.mean(np.square(f, dtype=np.float64)))
        self._rest = x[n:]
        self._work_s += time.perf_counter() - t0

    def _confidence(self, p: _Pass) -> tuple[str, float, float | None]:
        """The grammar's hypothesis, its confidence against the phone loop, and the llr
        behind it (None where a check of the words said 0)."""
        text, llr = self._llr(p)
        if llr is None:
            return text, 0.0, None
        z = (llr - self.speaker.shift() - self.cfg.llr_center) / self.cfg.llr_scale
        return text, 1.0 / (1.0 + math.exp(-max(min(z, 50.0), -50.0))), llr

    def _llr(self, p: _Pass) -> tuple[str, float | None]:
        """The grammar's hypothesis and its log-likelihood ratio against the phone loop per
        frame of speech, or None where the words cannot be speech."""
        hyp, phones = p.grammar.hyp(), p.phones.hyp()
        if hyp is None or not hyp.hypstr or phones is None:
            return "", None
        segments = list(p.grammar.seg())
        words = [s for s in segments if not s.word.startswith(("<", "[", "("))]
        speech = sum(s.end_frame - s.start_frame + 1 for s in words)
        if hyp.score <= 0.0 or phones.score <= 0.0 or speech <= 0:
            return hyp.hypstr, None  # a score too small to represent: nothing like speech
        # Words found where the voice activity detector heard no voice, or drawn out far
        # beyond any speaking rate, are noise.
        span = self._voiced[words[0].start_frame // 3 : words[-1].end_frame // 3 + 1]
        if not span or sum(span) < self.cfg.min_voiced * len(span):
            return hyp.hypstr, None
        # Voice outside the words is speech the sentence does not explain: more words than
        # a command has, or noise that the detector hears as voice.
        if sum(self._voiced) - sum(span) > self.cfg.max_unexplained * sum(self._voiced) + 2:
            return hyp.hypstr, None
        for i, w in enumerate(words):
            n_phones = len((p.grammar.lookup_word(w.word.split("(")[0]) or "x").split())
            longest = self.cfg.max_phone_s * n_phones + (  # the last word may be drawn out
                self.cfg.final_lengthening_s if i == len(words) - 1 else 0.0)
            if w.end_frame - w.start_frame + 1 > 100 * longest:
                return hyp.hypstr, None
        log = p.grammar.logmath.log  # scores come as base**score: back to the log domain
        # The search charges log(wip) * lw, shifted by 10 bits as its scores are, per word
        # and silence of the path.
        n = sum(1 for s in segments if not s.word.startswith(("(", "[")))
        extra = log(self.cfg.word_insertion_penalty / _DEFAULT_WIP) * self._lw / 1024 * n
        return hyp.hypstr, (log(hyp.score) - log(phones.score) - extra
                            + self.cfg.utterance_bonus) / speech

    def peek(self) -> Recognition | None:
        """The best whole sentence so far (for acting on "stop" before the endpointer closes)."""
        if not self._open:
            return None
        t0 = time.perf_counter()
        text, confidence, _ = self._confidence(self._heard_at())
        rec = judge(text, confidence, self.cfg.reject_below, self._samples / SAMPLE_RATE)
        ms = 1000 * (time.perf_counter() - t0)
        return with_times(rec, ms, ms)

    def finish(self) -> Recognition:
        """End the utterance and judge its hypothesis at the speaker's warp. The other warps'
        passes are ended, and the speaker's warp and level updated, only when the session
        next needs them (the next utterance): that is two thirds of the decoding after the
        decision, off the way from the end of speech to the command."""
        t0 = time.perf_counter()
        if not self._open:
            self.start()
        judged = self._heard_at()
        judged.end()
        text, confidence, llr = self._confidence(judged)
        meaning = interpret(text) if text else None
        whole = meaning is not None and (meaning.command is not None
                                         or meaning.answer is not None)
        self._open, self._unsettled = False, (judged, confidence, llr if whole else None)
        rec = judge(text, confidence, self.cfg.reject_below, self._samples / SAMPLE_RATE,
                    meaning)
        rec = replace(rec, features=(("ps_logit", _logit(confidence)),))
        latency = time.perf_counter() - t0
        return with_times(rec, 1000 * latency, 1000 * (latency + self._work_s))

    def _settle(self) -> None:
        """Learn from the last utterance: end the other passes, update the warp, the level
        and the speaker's fit."""
        if self._unsettled is None:
            return
        (judged, heard, llr), self._unsettled = self._unsettled, None
        for p in self._passes:
            if p is not judged:
                p.end()
        # The warp is chosen on the utterances before this one, so that no single utterance
        # is heard at whichever warp suits it best (that would favour chatter too).
        self.speaker.learn_warps([heard if p is judged else self._confidence(p)[1]
                                  for p in self._passes])
        self.speaker.learn_level(sum(self._voiced), self._voiced_power)
        self.speaker.learn_fit(llr, heard)
