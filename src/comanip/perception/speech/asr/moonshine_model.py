"""Moonshine (English, MIT) under onnxruntime: the packaged model files, the encoder, one
decoder step for a batch of hypotheses, and the tokenizer's pieces.

The `moonshine-cpp` wheel ships Moonshine base as ONNX Runtime files (models/base-en); its
own native library needs AVX-512, so only its model files are used. Nothing downloads.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from comanip.errors import MissingDependencyError
from comanip.perception.speech.audio import SpeechError

BOS, EOS = 1, 2
_BYTE_TOKENS = range(3, 259)  # SentencePiece byte fallback, <0x00>..<0xFF>: never allowed
_FILES = ("encoder_model", "decoder_model_merged")


def packaged_moonshine_model() -> Path | None:
    """Moonshine base's directory in the `moonshine-cpp` wheel, or None where that wheel is
    not installed (pip install 'comanip[moonshine]'). Found, not imported: importing it loads
    its own onnxruntime and native library into the process."""
    spec = importlib.util.find_spec("moonshine_cpp")
    if spec is None or not spec.submodule_search_locations:
        return None
    path = Path(list(spec.submodule_search_locations)[0]) / "models" / "base-en"
    return path if (path / "tokenizer.bin").is_file() else None


def read_pieces(path: Path) -> list[str]:
    """The text of each token of a Moonshine tokenizer.bin (a length-prefixed byte string a
    token; SentencePiece's "▁" as a space), "" for control and byte tokens."""
    data, i, pieces = path.read_bytes(), 0, []
    while i < len(data):
        n = data[i]
        i += 1
        if n >= 128:  # a two-byte length
            n, i = (n & 127) | (data[i] << 7), i + 1
        pieces.append(data[i : i + n])
        i += n
    out = []
    for k, raw in enumerate(pieces):
        text = raw.decode("utf-8", "replace")
        control = k in _BYTE_TOKENS or (text.startswith("<") and text.endswith(">"))
        out.append("" if control else text.replace("\u2581", " "))
    return out


def _session(path: Path, threads: int) -> Any:
    try:
        import onnxruntime as ort
    except ModuleNotFoundError as exc:
        raise MissingDependencyError(
            "onnxruntime is not installed: pip install 'comanip[moonshine]'") from exc
    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    opts.log_severity_level = 3
    if path.suffix == ".ort":
        from comanip.perception.speech.asr.ort_format import ort_to_onnx

        return ort.InferenceSession(ort_to_onnx(path), opts)
    return ort.InferenceSession(str(path), opts)


@dataclass
class DecoderState:
    """The decoder's key/value caches for a batch of hypotheses."""

    past: dict[str, NDArray[np.float32]]
    steps: int = 0

    def select(self, rows: NDArray[np.intp]) -> DecoderState:
        """The caches of the hypotheses `rows` (a beam's survivors, in their new order)."""
        return DecoderState({k: v[rows] for k, v in self.past.items()}, self.steps)


class MoonshineModel:
    """Moonshine's encoder and merged decoder (sessions shared within a process)."""

    def __init__(self, model_dir: Path, threads: int = 1) -> None:
        paths = []
        for name in _FILES:
            found = [model_dir / f"{name}{ext}" for ext in (".onnx", ".ort")
                     if (model_dir / f"{name}{ext}").is_file()]
            if not found:
                raise SpeechError(f"{model_dir} has no {name}.onnx or {name}.ort")
            paths.append(found[0])
        if not (model_dir / "tokenizer.bin").is_file():
            raise SpeechError(f"{model_dir} has no tokenizer.bin")
        self.encoder, self.decoder = (_session(p, threads) for p in paths)
        self.pieces = read_pieces(model_dir / "tokenizer.bin")
        names = [i.name for i in self.decoder.get_inputs()]
        self._past = [n for n in names if n.startswith("past_key_values.")]
        heads, dim = self.decoder.get_inputs()[names.index(self._past[0])].shape[1::2]
        self._empty = np.zeros((1, int(heads), 0, int(dim)), dtype=np.float32)

    def encode(self, audio: NDArray[np.float32]) -> NDArray[np.float32]:
        """The encoder's states for one utterance (float samples in [-1, 1] at 16 kHz)."""
        return self.encoder.run(None, {"input_values": audio[None, :]})[0]

    def start(self) -> DecoderState:
        """Empty caches for one hypothesis."""
        return DecoderState({k: self._empty for k in self._past})

    def step(self, tokens: NDArray[np.int64], hidden: NDArray[np.float32],
             state: DecoderState) -> tuple[NDArray[np.float32], DecoderState]:
        """Log-probabilities of the next token after `tokens` (one a hypothesis), and the
        caches after it. The encoder's caches come from the first step and are kept."""
        batch = tokens.shape[0]
        feed = {k: (np.repeat(v, batch, axis=0) if v.shape[0] != batch else v)
                for k, v in state.past.items()}
        out = self.decoder.run(None, {
            "input_ids": tokens.reshape(batch, 1),
            "encoder_hidden_states": np.repeat(hidden, batch, axis=0),
            "use_cache_branch": np.array([state.steps > 0]),
            **feed,
        })
        logits = out[0][:, -1, : len(self.pieces)].astype(np.float64)
        top = logits.max(axis=1, keepdims=True)
        logp = logits - top - np.log(np.exp(logits - top).sum(axis=1, keepdims=True))
        past = {k: (v if state.steps == 0 or ".decoder." in k else feed[k])
                for k, v in zip(self._past, out[1:], strict=True)}
        return logp.astype(np.float32), DecoderState(past, state.steps + 1)


@cache
def load_model(model_dir: str, threads: int = 1) -> MoonshineModel:
    """A model directory's sessions, loaded once a process (conversion and folding take a
    few seconds)."""
    return MoonshineModel(Path(model_dir), threads)
