"""Moonshine base constrained to the command grammar, on real espeak-ng and flite audio, with
the model files of the `moonshine` extra (moonshine-cpp)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from tests.conftest import require, require_path

from comanip.cli import main
from comanip.language.parser import parse_command
from comanip.perception.speech.asr.base import recognise
from comanip.perception.speech.asr.factory import make_recogniser
from comanip.perception.speech.asr.moonshine import MoonshineRecogniser
from comanip.perception.speech.asr.moonshine_model import packaged_moonshine_model
from comanip.perception.speech.audio import write_wav
from comanip.perception.speech.grammar import interpret

require("onnxruntime", extra="moonshine")
require("onnx", extra="moonshine")
MODEL = require_path(packaged_moonshine_model(), "Moonshine base (moonshine-cpp)", "moonshine")

# Phrasings and voices of their own: pocketsphinx's tests use others.
COMMANDS = ("move up five centimeters", "move backward", "close the gripper", "move home",
            "move left thirty millimeters", "go back to the previous pose", "stop",
            "activate compliance controller", "allow compliance x y z", "stop following")
VOICES = (("en-us", 160), ("en-gb", 150), ("en-us+f4", 140))
UNRELATED = ("the weather is nice today", "where are my keys", "this ply looks wrinkled",
             "turn on the lights", "the radio is too loud", "how many plies are left",
             "let me check the drawing", "we should take a break soon")


@pytest.fixture(scope="module")
def moonshine() -> MoonshineRecogniser:
    return MoonshineRecogniser()


def test_commands_in_three_voices_through_the_cli(clip, tmp_path: Path, capsys) -> None:
    paths = [write_wav(tmp_path / f"{v}-{i}.wav", clip(t, v, r))
             for v, r in VOICES for i, t in enumerate(COMMANDS)]
    listing = tmp_path / "list.txt"
    listing.write_text("\n".join(map(str, paths)) + "\n")
    assert main(["speech", "recognize", "--file", str(listing), "--json",
                 "--backend", "moonshine"]) == 0
    results = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    truth = [parse_command(t).to_json() for _ in VOICES for t in COMMANDS]
    exact = sum(r["command"] == t for r, t in zip(results, truth, strict=True))
    wrong = sum(r["command"] not in (None, t) for r, t in zip(results, truth, strict=True))
    words = sum(bool(r["text"]) and parse_command(r["text"]).to_json() == t
                for r, t in zip(results, truth, strict=True))
    assert {"ms_score", "ms_deficit"} <= set(results[0]["features"])
    # Measured: 28 of 30 exact, the words of 29; one wrong (en-gb's "move home" read "move
    # down" at 0.996: beside pocketsphinx, their disagreement lowers that).
    assert words >= 28, results
    assert exact >= 26, results
    assert wrong <= 1, results


def test_unrelated_speech_is_forced_into_a_sentence_and_rejected(moonshine, clip) -> None:
    scores, command_scores = [], []
    for text in UNRELATED:
        rec = recognise(moonshine, clip(text, "en-us", 160))
        assert rec.rejected and rec.command is None, (text, rec)
        # Forced into a command, it is far from sure of it (chatter such as "thank you"
        # is a sentence that means nothing: rejected whatever its confidence).
        assert interpret(rec.text).command is None or rec.confidence < 0.2, (text, rec)
        scores.append(dict(rec.features)["ms_score"])
    for text in ("move up", "open the gripper", "stop"):
        rec = recognise(moonshine, clip(text, "en-us", 160))
        assert rec.command == parse_command(text) and rec.confidence >= 0.8, rec
        command_scores.append(dict(rec.features)["ms_score"])
    # Measured: chatter -10.2 at best (most give up at -50), these commands -7.8 at worst.
    assert max(scores) < min(command_scores), (scores, command_scores)


def test_the_default_in_noise_at_20_db(clip) -> None:
    """pocketsphinx+moonshine, the default: pocketsphinx's "stop" at once, Moonshine's
    reading with the calibrated confidence for the rest."""
    recogniser = make_recogniser("pocketsphinx+moonshine")
    texts = ("move up", "open the gripper", "move left", "approach", "follow my hand",
             "move home", "stop", "the weather is nice today", "where are my keys")
    got = [recognise(recogniser, clip(t, v, r, 20.0)) for t in texts
           for v, r in (("en-us", 160), ("en-gb", 150))]
    print([(g.text, round(g.confidence, 2)) for g in got])
    truth = [parse_command(t) if i < 7 else None for i, t in enumerate(texts)
             for _ in range(2)]
    exact = sum(g.command == t for g, t in zip(got, truth, strict=True) if t is not None)
    acted = [g for g, t in zip(got, truth, strict=True) if t is None and not g.rejected]
    # Measured: 11 of 14 (both voices' "move up" and en-gb's "move home" read "no" and
    # rejected: Moonshine hears the leading noise as a word); no chatter acted on.
    assert exact >= 10, got
    assert acted == [], acted


def test_the_rebuilt_onnx_model_computes_what_the_ort_file_does(moonshine) -> None:
    import onnxruntime as ort

    x = np.random.default_rng(0).normal(0, 0.05, 16000).astype(np.float32)
    original = ort.InferenceSession(str(MODEL / "encoder_model.ort"))
    want = original.run(None, {"input_values": x[None]})[0]
    got = moonshine.model.encode(x)
    assert got.shape == want.shape
    np.testing.assert_allclose(got, want, atol=2e-3 * float(np.abs(want).max()))
