"""Where to put the recogniser's confidence centre: a sweep on a calibration set that
benchmarks/speech.py does not use (other espeak-ng voices, generated phrasings of the
commands, other chatter), clean and at 20 dB SNR. Each clip is decoded once; the
confidence is recomputed for every centre from the log-likelihood ratio.

    .venv/bin/python benchmarks/speech_calibration.py [--centres 8 10 12 14 16] [--warp W ...]
        [--noise-suppression LEVEL]
"""

from __future__ import annotations

import argparse
import math
import random
import time
import zlib
from dataclasses import replace

import numpy as np

from comanip.coordinator.language import example_phrases
from comanip.coordinator.parser import parse_command
from comanip.perception.speech.asr import PocketsphinxConfig, PocketsphinxRecogniser, recognise
from comanip.perception.speech.audio import in_room
from comanip.perception.speech.cli import add_noise_suppression_arg
from comanip.perception.speech.denoise import suppressor_at
from comanip.perception.speech.grammar import interpret
from comanip.perception.speech.tts import EspeakSynthesiser

VOICES = (("en-us+m1", 170), ("en-us+f2", 160), ("en-gb-x-rp", 165), ("en-029", 155),
          ("en-us-nyc", 180))
CHATTER = (
    "are you going to the canteen", "the van is outside", "I left my phone in the car",
    "how was your weekend", "we need to order more gloves", "check the humidity first",
    "the cutter is blunt again", "what did the customer say", "who is on the night shift",
    "the autoclave cycle takes four hours", "I will get a coffee", "this one goes on the top",
    "can I borrow your pen", "the radio is too loud", "it has started raining",
    "the boss is coming at two", "mind the cable on the floor", "pass the roller please",
    "that part looks perfect", "let me take a picture of it", "see you tomorrow",
    "the second batch is delayed", "my back hurts a bit", "is this the last ply",
    "we are almost done here", "the vacuum bag has a leak", "put the offcuts in the bin",
    "open the door for me", "what's the plan for today", "thanks a lot",
)


def main() -> None:
    """Decode the calibration set; print exact commands and accepted chatter per centre."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--centres", type=float, nargs="+", default=[8, 10, 12, 14, 16])
    parser.add_argument("--warp", type=float, nargs="+",
                        default=PocketsphinxConfig().frequency_warps, metavar="W",
                        help="pocketsphinx's speaker frequency warps to choose from")
    add_noise_suppression_arg(parser)
    args = parser.parse_args()
    wall0 = time.perf_counter()
    base = PocketsphinxConfig(reject_below=0.0, frequency_warps=tuple(args.warp))
    phrases = example_phrases(random.Random(11), 80)
    # (condition, is chatter, parses to the truth, llr or None where a hard check said 0)
    rows: list[tuple[str, bool, bool, float | None]] = []
    for voice, rate in VOICES:
        synth = EspeakSynthesiser(voice, rate)
        recogniser = PocketsphinxRecogniser(base)  # a new speaker: a new session
        for condition, snr in (("clean", None), ("20 dB", 20.0)):
            # One microphone stream per voice and condition: the suppressor learns its noise.
            suppressor = suppressor_at(args.noise_suppression)
            for text in (*phrases, *CHATTER):
                rng = np.random.default_rng(zlib.crc32(f"{text}|{voice}|{snr}".encode()))
                clip = in_room(synth.synthesise(text), rng, snr)
                rec = recognise(recogniser, suppressor.clip(clip) if suppressor else clip)
                meaning = interpret(rec.text) if rec.text else None
                chatter = text in CHATTER
                exact = not chatter and meaning is not None and (
                    meaning.command == parse_command(text))
                valid = meaning is not None and (
                    meaning.command is not None or meaning.answer is not None)
                c = min(max(rec.confidence, 1e-300), 1 - 1e-16)
                llr = (base.llr_center + base.llr_scale * math.log(c / (1 - c))
                       if rec.confidence > 0.0 and valid else None)
                rows.append((condition, chatter, exact, llr))
        print(f"  {synth.name} done ({time.perf_counter() - wall0:.0f} s)", flush=True)
    print("\n| centre | exact, clean | exact, 20 dB | chatter accepted, clean | "
          "chatter accepted, 20 dB |\n|---|---|---|---|---|")
    for centre in args.centres:
        cfg = replace(base, llr_center=centre)
        cells = []
        for chatter_column in (False, True):
            for condition in ("clean", "20 dB"):
                sel = [r for r in rows if r[0] == condition and r[1] is chatter_column]
                hit = [r[3] is not None and r[3] >= cfg.llr_center and (chatter_column or r[2])
                       for r in sel]
                cells.append(f"{100 * np.mean(hit):.1f} %")
        print(f"| {centre:g} | " + " | ".join(cells) + " |")
    print(f"\n{len(rows)} clips at frequency warps {tuple(args.warp)}, noise suppression "
          f"{args.noise_suppression}; the default centre is "
          f"{PocketsphinxConfig().llr_center:g}; "
          f"wall time {time.perf_counter() - wall0:.0f} s")


if __name__ == "__main__":
    main()
