"""Speech benchmark: every command form, several voices, clean and in noise, plus chatter.

The corpus is made at run time: every command form of the language with its slot values
(and extra distances), spoken by espeak-ng voices and rates (and flite's when installed),
in a quiet room (a realistic noise floor, not digital silence) and with pink noise at 20
and 10 dB SNR; plus unrelated sentences that must not become commands. Each clip streams
through the endpointer and the recogniser as a microphone would deliver it. Also timed:
"stop" spoken while the simulated robot moves, to the robot decelerating.

    .venv/bin/python benchmarks/speech.py [--quick] [--jobs N]
        [--backend pocketsphinx|whisper|pocketsphinx+whisper|moonshine|pocketsphinx+moonshine]
        [--whisper-model DIR] [--moonshine-model DIR] [--warp W [W ...]]
        [--noise-suppression LEVEL] [--no-real]

The real recordings of Debian's pocketsphinx-testdata and asterisk-core-sounds-en-wav are
heard last, through the same pipeline, and get a table of their own.
"""

from __future__ import annotations

import argparse
import functools
import os
import random
import shutil
import time
import zlib
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from comanip.cli.speech import add_backend_args
from comanip.language import numbers
from comanip.language.commands import StopCommand
from comanip.language.parser import parse_command
from comanip.language.rules import canonical_phrases
from comanip.perception.speech.asr.base import Recogniser, Recognition
from comanip.perception.speech.asr.calibration import expected_calibration_error
from comanip.perception.speech.asr.factory import (
    combined_sphinx_config,
    default_backend,
    make_recogniser,
)
from comanip.perception.speech.asr.sphinx_config import PocketsphinxConfig
from comanip.perception.speech.audio import ArraySource, Samples, in_room, speech_bounds
from comanip.perception.speech.denoise import NoiseSuppressor, SuppressorConfig, suppressor_at
from comanip.perception.speech.gate import GateConfig
from comanip.perception.speech.grammar import interpret
from comanip.perception.speech.pipeline import Heard, SpeechPipeline
from comanip.perception.speech.recordings import REAL_CLIPS, RealClip, missing_clips
from comanip.perception.speech.tts import EspeakSynthesiser, FliteSynthesiser, Synthesiser

UNRELATED = (
    "the weather is nice today", "I had coffee this morning", "where are my keys",
    "let's have lunch at noon", "can you hear me now", "this ply looks wrinkled",
    "turn on the lights", "what time is it", "please pass me the scissors",
    "the meeting starts at three", "I think we need more resin", "did you see the game",
    "hold on a second", "that looks about right", "my hands are getting tired",
    "let me check the drawing", "the mold is still warm", "we should take a break soon",
    "how many plies are left", "nice work everyone", "is the oven ready yet",
    "can you open the window", "I will be back in five minutes", "the tape is over there",
    "who moved my gloves", "we are running late", "put the roller on the bench",
    "this edge needs more pressure", "go and ask the supervisor", "the left side is fine",
    "could you call me later", "thanks for the help", "it is getting cold in here",
    "write that down please", "the batch number is wrong", "bring another sheet",
    "I can't find the release film", "let's start again", "that was close", "good morning",
)
CONDITIONS: tuple[tuple[str, float | None], ...] = (("clean", None), ("20 dB", 20.0),
                                                    ("10 dB", 10.0))


def voices(quick: bool) -> list[Synthesiser]:
    """espeak-ng voices, variants and rates; flite's voices when flite is installed."""
    out: list[Synthesiser] = [EspeakSynthesiser(v, r) for v, r in (
        ("en-us", 160), ("en-us+f3", 175), ("en-us+m3", 190), ("en-us+f4", 140),
        ("en-gb", 150))]
    if shutil.which("flite"):
        out += [FliteSynthesiser(v) for v in ("slt", "rms")]
    return out[::3] if quick else out


def commands(quick: bool) -> list[str]:
    """Every command form with its slot values, plus distances beyond the canonical one."""
    rng = random.Random(7)
    extra = []
    for n in (1, 5, 12, 35, 50, 150, 250):
        unit = rng.choice(("millimeters", "centimeters"))
        direction = rng.choice(("up", "down", "left", "right", "forward", "backward"))
        extra.append(f"move {direction} {numbers.number_to_words(n)} {unit}")
    extra += ["move left half a meter", "go up two and a half centimeters",
              "move forward a hundred and five millimeters"]
    phrases = canonical_phrases() + extra
    # The quick quarter with "stop" in it, whose latency has a target of its own.
    return phrases[::4] + ["stop"] if quick else phrases


def _hear(recogniser: Recogniser, clip: Samples, early_s: float | None,
          commit_s: float | None, suppressor: NoiseSuppressor | None) -> list[Heard]:
    pipeline = SpeechPipeline(recogniser, early_stop_s=early_s, early_commit_s=commit_s,
                              suppression=suppressor)
    return list(pipeline.run(ArraySource(clip).blocks()))


def _rng(*key: object) -> np.random.Generator:
    return np.random.default_rng(zlib.crc32(repr(key).encode()))


def stop_reaction(recogniser: Recogniser, synth: Synthesiser,
                  early_s: float | None, suppression: int) -> float:
    """End of a spoken "stop" to the moving simulated robot decelerating [s]."""
    from comanip.sim.session import simulated_session

    loop, node = simulated_session()
    trace: list[tuple[float, float]] = []
    loop.observers.append(lambda s, c: trace.append(
        (s.t, float(np.linalg.norm(s.jacobian[:3] @ s.dq)))))
    node.submit("go slower")
    node.submit("move forward 30 centimeters")
    loop.run_for(0.8)
    raw = synth.synthesise("stop")
    clip = in_room(raw, _rng("stop", synth.name), lead_s=0.3, tail_s=1.0)
    t0 = loop.time
    t_end = t0 + 0.3 + speech_bounds(raw)[1]
    pipeline = SpeechPipeline(recogniser, early_stop_s=early_s,
                              suppression=suppressor_at(suppression))
    block = 480
    for i in range(0, clip.size, block):
        loop.run_until(lambda i=i: loop.time >= t0 + (i + block) / 16000 - 1e-9, 1.0)
        for h in pipeline.feed(clip[i : i + block]):
            if isinstance(h.recognition.command, StopCommand):
                loop.run_until(lambda h=h: loop.time >= t0 + h.ready_s - 1e-9, 1.0)
                node.submit(h.recognition.command, source="voice")
    loop.run_for(0.5)
    t, v = np.array(trace).T
    v_end = float(np.interp(t_end, t, v))
    slowing = t[(t >= t_end) & (v < 0.9 * v_end)]
    return float(slowing[0] - t_end) if slowing.size else float("nan")


def measure(synth: Synthesiser, phrases: list[str], sentences: tuple[str, ...],
            early_s: float | None, commit_s: float | None, backend: str = "pocketsphinx",
            whisper_model: str | None = None, threads: int = 1,
            warps: Sequence[float] | None = None, suppression: int = SuppressorConfig().level,
            moonshine_model: str | None = None
            ) -> tuple[dict[str, dict[str, list[float]]], float]:
    """One voice: per condition the benchmark's lists, and the time from a spoken "stop" to
    the robot decelerating. A fresh recogniser per voice, so the figures do not depend on
    which process measured which voices before. One noise suppressor per condition, as on
    one microphone stream: it goes on learning the noise from clip to clip."""
    recogniser = make_recogniser(backend, whisper_model, threads, warps, moonshine_model)
    gate = GateConfig()
    said = {t: synth.synthesise(t) for t in (*phrases, *sentences)}
    rows: dict[str, dict[str, list[float]]] = {}
    for name, snr in CONDITIONS:
        r = rows.setdefault(name, {k: [] for k in (
            "exact", "right_words", "rejected", "wrong", "wrong_unasked", "right_asked",
            "false_accept", "false_acted", "latency_ms",
            "end_to_result_s", "stop_to_result_s", "stray_stop", "early", "confidence",
            "confidence_right")})
        suppressor = suppressor_at(suppression)
        for text in (*phrases, *sentences):
            clip = in_room(said[text], _rng(text, synth.name, snr), snr)
            heard = _hear(recogniser, clip, early_s, commit_s, suppressor)
            accepted = [h for h in heard if not h.recognition.rejected]
            end = 0.3 + speech_bounds(said[text])[1]
            for h in heard:
                r["latency_ms"].append(h.recognition.latency_ms)
            got = accepted[-1].recognition if accepted else None
            truth = None if text in sentences else parse_command(text)
            if accepted and text not in sentences:
                key = "stop_to_result_s" if isinstance(truth, StopCommand) else "end_to_result_s"
                r[key].append(accepted[-1].ready_s - end)
            # An early "stop" halts for nothing, unless the text is one or begins with "stop"
            # ("stop listening": stop first, by design).
            if not (isinstance(truth, StopCommand) or text.startswith("stop")):
                r["stray_stop"].append(any(h.early and isinstance(
                    h.recognition.command, StopCommand) for h in heard))
            if got is not None:
                r["early"].append(accepted[-1].early)
            # The confidence against whether the reading is right, wherever the reading
            # says a command (accepted or not): what the calibration promises.
            reading = (accepted or heard)[-1].recognition if heard else None
            meant = interpret(reading.text).command if reading and reading.text else None
            if reading is not None and meant is not None:
                r["confidence"].append(reading.confidence)
                r["confidence_right"].append(text not in sentences and meant == truth)
            if text in sentences:
                r["false_accept"].append(got is not None)
                r["false_acted"].append(got is not None and got.command is not None
                                        and not gate.must_confirm(got))
                continue
            exact = got is not None and got.command == truth
            r["exact"].append(exact)
            # The recogniser's words, whatever their confidence: what a perfect confidence
            # measure could accept at most.
            words = (accepted or heard)[-1].recognition.text if heard else ""
            r["right_words"].append(bool(words) and interpret(words).command == truth)
            r["rejected"].append(got is None)
            wrong = got is not None and not exact
            r["wrong"].append(wrong)
            r["wrong_unasked"].append(wrong and got is not None and not gate.must_confirm(got))
            # What the gate's questions cost: right commands that wait for a "yes".
            r["right_asked"].append(exact and got is not None and gate.must_confirm(got))
    return rows, stop_reaction(recogniser, synth, early_s, suppression)


def real_voices(backend: str, whisper_model: str | None, warps: Sequence[float] | None,
                suppression: int, early_s: float | None, commit_s: float | None,
                moonshine_model: str | None = None
                ) -> list[tuple[RealClip, Recognition | None, float]]:
    """The real recordings (`comanip.perception.speech.recordings`) streamed through the
    pipeline, a session of their own: per clip, what was accepted and the end of its audio
    to the command [s] (nan where nothing was)."""
    recogniser = make_recogniser(backend, whisper_model, 2, warps, moonshine_model)
    out = []
    for c in REAL_CLIPS:
        raw = c.samples()
        clip = in_room(raw, _rng(c.name))
        heard = _hear(recogniser, clip, early_s, commit_s, suppressor_at(suppression))
        accepted = [h for h in heard if not h.recognition.rejected]
        end = 0.3 + speech_bounds(raw)[1]
        out.append((c, accepted[-1].recognition if accepted else None,
                    accepted[-1].ready_s - end if accepted else float("nan")))
    return out


def print_real(rows: list[tuple[RealClip, Recognition | None, float]]) -> None:
    """The real recordings' table: per clip, and the totals."""
    gate = GateConfig()
    print("\n| real recording | said | heard | verdict |\n|---|---|---|---|")
    exact = acted = 0
    for c, rec, delay in rows:
        want = interpret(c.means) if c.means else None
        right = rec is not None and want is not None and (rec.command, rec.answer) == (
            want.command, want.answer)
        exact += right
        acted_on = c.means is None and rec is not None and rec.command is not None and (
            not gate.must_confirm(rec))
        acted += acted_on
        verdict = ("exact" if right else "missed") if c.means else (
            "acted on" if acted_on else "asked back" if rec is not None else "rejected")
        heard = f"{rec.text!r} ({rec.confidence:.2f}, {1000 * delay:.0f} ms)" if rec else "-"
        print(f"| {c.name} | {c.said} | {heard} | {verdict} |")
    n_cmd = sum(c.means is not None for c, _, _ in rows)
    print(f"\nreal recordings: {exact} of {n_cmd} commands exact; {acted} of "
          f"{len(rows) - n_cmd} unrelated recordings acted on without asking")


def main() -> None:
    """Run the benchmark and print its tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a quarter of the commands, "
                        "a third of the voices, half the unrelated sentences")
    parser.add_argument("--early-stop-s", type=float, default=SpeechPipeline.EARLY_STOP_S,
                        metavar="S", help="quiet after which a 'stop' is acted on before the "
                        f"endpointer closes (default {SpeechPipeline.EARLY_STOP_S}; 0: never)")
    parser.add_argument("--early-commit-s", type=float,
                        default=SpeechPipeline.EARLY_COMMIT_S, metavar="S",
                        help="quiet after which a whole command nothing continues is acted on "
                        f"(default {SpeechPipeline.EARLY_COMMIT_S}; 0: wait for the endpointer)")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                        help="voices measured in parallel processes (default: 2)")
    parser.add_argument("--reliability-png", metavar="FILE", help="draw the confidence's "
                        "reliability diagram there")
    parser.add_argument("--no-real", action="store_true", help="leave out the real "
                        "recordings (comanip.perception.speech.recordings)")
    add_backend_args(parser)  # --backend, --whisper-model, --warp, --noise-suppression
    args = parser.parse_args()
    args.backend = args.backend or default_backend()
    early_s, commit_s = args.early_stop_s or None, args.early_commit_s or None
    wall0 = time.perf_counter()
    sphinx = (combined_sphinx_config() if args.backend == "pocketsphinx+moonshine"
              else PocketsphinxConfig())
    warps = args.warp or sphinx.frequency_warps
    synths, phrases = voices(args.quick), commands(args.quick)
    sentences = UNRELATED[::2] if args.quick else UNRELATED
    print(f"{len(phrases)} commands and {len(sentences)} unrelated sentences x "
          f"{len(synths)} voices ({', '.join(s.name for s in synths)}) x "
          f"{len(CONDITIONS)} conditions; 'stop' acted on after {early_s} s of quiet, whole "
          f"commands after {commit_s} s; {args.backend}, frequency warps "
          f"{warps}, noise suppression "
          f"{args.noise_suppression}; "
          f"{args.jobs} processes", flush=True)
    rows: dict[str, dict[str, list[float]]] = {}
    per_voice: dict[str, dict[str, dict[str, list[float]]]] = {}
    reactions: list[float] = []
    threads = max(1, (os.cpu_count() or 1) // max(1, args.jobs))
    work = functools.partial(measure, phrases=phrases, sentences=sentences, early_s=early_s,
                             commit_s=commit_s, backend=args.backend,
                             whisper_model=args.whisper_model, threads=threads, warps=args.warp,
                             suppression=args.noise_suppression,
                             moonshine_model=args.moonshine_model)
    with ProcessPoolExecutor(max(1, args.jobs)) as pool:
        results = pool.map(work, synths)
        for synth, (voice_rows, reaction) in zip(synths, results, strict=True):
            for name, r in voice_rows.items():
                for key, xs in r.items():
                    rows.setdefault(name, {}).setdefault(key, []).extend(xs)
            per_voice[synth.name] = voice_rows
            reactions.append(reaction)
            print(f"  {synth.name} done ({time.perf_counter() - wall0:.0f} s)", flush=True)

    def pct(xs: Sequence[float]) -> str:
        return f"{100 * float(np.mean(xs)):5.1f} %" if xs else "  n/a"

    print("\n| condition | exact | right words, any confidence | rejected | wrong "
          "| wrong, not asked back | right, asked back | false accepts "
          "| false accepts acted on without asking | decoding after the decision [ms] median "
          "/ p95 | end of speech -> command [ms] median / p95 | acted on before the endpointer "
          "| stray early stops |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, r in rows.items():
        lat, e2r = np.array(r["latency_ms"]), 1000 * np.array(r["end_to_result_s"])
        print(f"| {name} | {pct(r['exact'])} | {pct(r['right_words'])} | {pct(r['rejected'])} "
              f"| {pct(r['wrong'])} "
              f"| {pct(r['wrong_unasked'])} | {pct(r['right_asked'])} "
              f"| {pct(r['false_accept'])} "
              f"| {pct(r['false_acted'])} "
              f"| {np.median(lat):.1f} / {np.percentile(lat, 95):.1f} "
              f"| {np.median(e2r):.0f} / {np.percentile(e2r, 95):.0f} | {pct(r['early'])} "
              f"| {pct(r['stray_stop'])} |")
    stops = 1000 * np.concatenate([r["stop_to_result_s"] for r in rows.values()])
    if stops.size:
        print(f"\nend of a spoken 'stop' -> the command: median {np.median(stops):.0f} ms, "
              f"p95 {np.percentile(stops, 95):.0f} ms over {stops.size} (the table's column "
              "is every other command)")
    conf = np.concatenate([r["confidence"] for r in rows.values()])
    conf_right = np.concatenate([r["confidence_right"] for r in rows.values()])
    per = ", ".join(
        f"{name} {expected_calibration_error(r['confidence'], r['confidence_right']):.3f}"
        for name, r in rows.items())
    print(f"\nconfidence of the readings that say a command: expected calibration error "
          f"{expected_calibration_error(conf, conf_right):.3f} over {conf.size} readings "
          f"({per})")
    if args.reliability_png:
        from speech_confidence import reliability_png

        reliability_png({args.backend: (conf, conf_right.astype(float))}, args.reliability_png)
        print(f"reliability diagram: {args.reliability_png}")
    conditions = [name for name, _ in CONDITIONS]
    print("\n| voice | exact, clean | right words, clean | "
          + " | ".join(f"false accepts, {c}" for c in conditions) + " |\n|---|---|---|"
          + "---|" * len(conditions))
    for name, vr in per_voice.items():
        print(f"| {name} | {pct(vr['clean']['exact'])} | {pct(vr['clean']['right_words'])} | "
              + " | ".join(pct(vr[c]["false_accept"]) for c in conditions) + " |")
    if not args.no_real and not missing_clips():
        print_real(real_voices(args.backend, args.whisper_model, args.warp,
                               args.noise_suppression, early_s, commit_s,
                               args.moonshine_model))
    print(f"\n'stop' spoken while moving at 0.1 m/s -> robot decelerating: median "
          f"{1000 * np.nanmedian(reactions):.0f} ms, max {1000 * np.nanmax(reactions):.0f} ms "
          f"over {len(reactions)} voices (target <= 300 ms)")
    print(f"\nwall time {time.perf_counter() - wall0:.0f} s")


if __name__ == "__main__":
    main()
