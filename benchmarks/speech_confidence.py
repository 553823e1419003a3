"""The calibrated confidence: fit P(right) per backend on a calibration corpus, judge it on
held-out clips (expected calibration error, reliability diagram).

Calibration corpus: benchmarks/speech_calibration.py's espeak-ng voices, generated phrasings
of the commands and its chatter. Held out (--held-out): benchmarks/speech.py's quick voices,
commands and unrelated sentences; benchmarks/speech.py itself also prints the ECE of the
shipped confidence on what it hears. Clean, at 20 and at 10 dB SNR. Each clip is decoded
once by pocketsphinx (one warp, as beside Moonshine; a session per voice) and by
constrained Moonshine; the combination's features (both, and whether they agree) come from
the two readings. Only readings that say a command or an answer count (the rest are
rejected whatever their confidence); such a reading is right when it is what was said.

    .venv/bin/python benchmarks/speech_confidence.py [--quick] [--held-out] [--jobs N]
        [--png FILE] [--rows FILE.json] [--from-rows FILE.json]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import time
import zlib
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np
import speech
import speech_calibration

from comanip.language.parser import parse_command
from comanip.language.rules import example_phrases
from comanip.perception.speech.asr.base import recognise
from comanip.perception.speech.asr.calibration import (
    expected_calibration_error,
    fit_logistic,
)
from comanip.perception.speech.asr.combined import COMBINED_CALIBRATION
from comanip.perception.speech.asr.factory import combined_sphinx_config
from comanip.perception.speech.asr.moonshine import (
    MOONSHINE_CALIBRATION,
    MoonshineRecogniser,
    moonshine_features,
)
from comanip.perception.speech.asr.sphinx import PocketsphinxRecogniser
from comanip.perception.speech.audio import in_room
from comanip.perception.speech.grammar import interpret
from comanip.perception.speech.tts import EspeakSynthesiser, Synthesiser

CONDITIONS = (("clean", None), ("20 dB", 20.0), ("10 dB", 10.0))
FEATURES = {
    "moonshine": ("ms_log_cost", "ms_log_deficit"),
    "pocketsphinx+moonshine": ("ms_log_cost", "ms_log_deficit", "agree"),
}
DEFAULTS = {"moonshine": MOONSHINE_CALIBRATION, "pocketsphinx+moonshine": COMBINED_CALIBRATION}


def _meaning(text: str) -> Any:
    m = interpret(text) if text else None
    return None if m is None or (m.command is None and m.answer is None) else (m.command,
                                                                               m.answer)


def _decode(task: tuple[str, Synthesiser, list[str], list[str]]) -> list[dict[str, Any]]:
    """One voice through every condition: per clip, both readings and their features."""
    corpus, synth, phrases, chatter = task
    ps, ms = PocketsphinxRecogniser(combined_sphinx_config()), MoonshineRecogniser()
    rows = []
    for condition, snr in CONDITIONS:
        for text in (*phrases, *chatter):
            rng = np.random.default_rng(zlib.crc32(repr((text, synth.name, snr)).encode()))
            clip = in_room(synth.synthesise(text), rng, snr)
            a, b = recognise(ps, clip), recognise(ms, clip)
            truth = None if text in chatter else (parse_command(text), None)
            rows.append({"corpus": corpus, "voice": synth.name, "condition": condition,
                         "said": text, "truth_is_command": truth is not None,
                         "ps_text": a.text, "ms_text": b.text,
                         "ps_right": truth is not None and _meaning(a.text) == truth,
                         "ms_right": truth is not None and _meaning(b.text) == truth,
                         "agree": float(_meaning(b.text) is not None
                                        and _meaning(b.text) == _meaning(a.text)),
                         **dict(a.features), **dict(b.features),
                         "ms_ms": b.latency_ms})
    return rows


def tasks(quick: bool, held_out: bool) -> list[tuple[str, Synthesiser, list[str], list[str]]]:
    """The calibration voices, and the benchmark's quick (held-out) voices."""
    phrases = example_phrases(random.Random(11), 16 if quick else 40)
    calib = [("calibration", EspeakSynthesiser(v, r), phrases,
              list(speech_calibration.CHATTER[:: 3 if quick else 1]))
             for v, r in speech_calibration.VOICES]
    held = [("held-out", s, speech.commands(True), list(speech.UNRELATED[::2]))
            for s in speech.voices(True)]
    return calib + (held if held_out else [])


def _usable(rows: list[dict[str, Any]], backend: str) -> list[dict[str, Any]]:
    """Rows whose reading (of this backend) says a command or an answer."""
    key = "ps_text" if backend == "pocketsphinx" else "ms_text"
    return [r for r in rows if _meaning(r[key]) is not None]


def _right(r: dict[str, Any], backend: str) -> bool:
    return bool(r["ps_right"] if backend == "pocketsphinx" else r["ms_right"])


def reliability_png(curves: dict[str, tuple[np.ndarray, np.ndarray]], path: str) -> None:
    """Accuracy against confidence in ten bins per backend, with the clips per bin."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 5))
    ax.plot([0, 1], [0, 1], color="grey", lw=0.8, ls="--")
    for name, (p, y) in curves.items():
        which = np.minimum((p * 10).astype(int), 9)
        bins = [b for b in range(10) if np.any(which == b)]
        xs = [p[which == b].mean() for b in bins]
        ys = [y[which == b].mean() for b in bins]
        ax.plot(xs, ys, marker="o", label=f"{name} (ECE {expected_calibration_error(p, y):.3f})")
        for b, xb, yb in zip(bins, xs, ys, strict=True):
            ax.annotate(str(int(np.sum(which == b))), (xb, yb), textcoords="offset points",
                        xytext=(4, -10), fontsize=7)
    ax.set(xlabel="confidence", ylabel="fraction right", xlim=(0, 1), ylim=(0, 1),
           title="Held-out clips: calibrated confidence")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="16 calibration phrases and a "
                        "third of the chatter")
    parser.add_argument("--held-out", action="store_true", help="also decode the benchmark's "
                        "quick voices and judge the fit on them")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--rows", metavar="FILE", help="write the decoded rows (JSON)")
    parser.add_argument("--from-rows", metavar="FILE", help="fit on rows written before")
    parser.add_argument("--png", default="speech_reliability.png", metavar="FILE")
    args = parser.parse_args()
    t0 = time.perf_counter()
    if args.from_rows:
        rows = json.loads(open(args.from_rows).read())
    else:
        rows = []
        with ProcessPoolExecutor(max(1, args.jobs)) as pool:
            for got in pool.map(_decode, tasks(args.quick, args.held_out)):
                rows += got
                print(f"  {got[0]['corpus']} {got[0]['voice']} ({time.perf_counter() - t0:.0f} s)",
                      flush=True)
        if args.rows:
            with open(args.rows, "w") as f:
                json.dump(rows, f)
    for r in rows:  # the features as the recogniser computes them from its raw sums
        r.update(moonshine_features(r["ms_score"], r["ms_deficit"]))
    calib = [r for r in rows if r["corpus"] == "calibration"]
    held = [r for r in rows if r["corpus"] == "held-out"]
    print(f"{len(calib)} calibration clips, {len(held)} held-out clips"
          + ("" if held else " (the ECE columns are in sample)"))
    curves = {}
    print("\n| backend | fitted model | readings (calibration / held out) | right | "
          "ECE held out, fitted | ECE held out, as shipped |\n|---|---|---|---|---|---|")
    for backend, names in FEATURES.items():
        fit_rows = _usable(calib, backend)
        test_rows = _usable(held, backend) or fit_rows  # no held-out clips: in sample
        model = fit_logistic(fit_rows, [_right(r, backend) for r in fit_rows], names)
        y = np.array([_right(r, backend) for r in test_rows], dtype=float)
        p = np.array([model(r) for r in test_rows])
        shipped = DEFAULTS[backend]
        ece_shipped = f"{expected_calibration_error([shipped(r) for r in test_rows], y):.3f}"
        weights = ", ".join(f"{n}: {w:.4g}" for n, w in model.weights)
        print(f"| {backend} | bias {model.bias:.4g}; {weights} | {len(fit_rows)} / "
              f"{len(test_rows)} | {100 * y.mean():.1f} % | "
              f"{expected_calibration_error(p, y):.3f} | {ece_shipped} |")
        print(f"    Logistic({tuple((n, round(w, 4)) for n, w in model.weights)}, "
              f"{model.bias:.4f})")
        curves[backend] = (p, y)
    reliability_png(curves, args.png)
    print(f"\nreliability diagram: {args.png}; wall time {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
