"""Real human recordings from Debian packages, for the tests and the benchmark.

`pocketsphinx-testdata` (BSD): "go forward ten meters", a man's digits and numbers, card
names, LibriVox sentences. `asterisk-core-sounds-en-wav` (CC-BY-SA-3.0): one woman's
prompts ("no", "sorry", "hello world"...). Two of them are commands or answers of the
language; the rest must not become commands. The set-up installs both packages.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from comanip.perception.speech.audio import Samples, read_wav

POCKETSPHINX = Path("/usr/share/pocketsphinx/test/data")
ALLISON = Path("/usr/share/asterisk/sounds/en_US_f_Allison")


@dataclass(frozen=True)
class RealClip:
    """A recording and what it says; `means` is the sentence of the language it is (a
    command or an answer), or None where it must be rejected."""

    path: Path
    said: str
    means: str | None = None

    @property
    def name(self) -> str:
        return self.path.name

    def samples(self) -> Samples:
        """16 kHz int16 (.raw files are headerless 16 kHz int16)."""
        if self.path.suffix == ".raw":
            return np.fromfile(self.path, dtype="<i2").astype(np.int16)
        return read_wav(self.path)


_LIBRIVOX = POCKETSPHINX / "librivox"
REAL_CLIPS: tuple[RealClip, ...] = (
    RealClip(POCKETSPHINX / "goforward.raw", "go forward ten meters", "go forward ten meters"),
    RealClip(ALLISON / "vm-no.wav", "no", "no"),
    RealClip(POCKETSPHINX / "something.raw", "go somewhere and do something"),
    RealClip(POCKETSPHINX / "numbers.raw", "thirty three forty six ninety two"),
    RealClip(POCKETSPHINX / "tidigits" / "dhd.2934z.raw", "two nine three four zero"),
    *(RealClip(POCKETSPHINX / "cards" / f"00{i}.wav", said) for i, said in enumerate(
        ("ten of clubs", "four queen of clubs", "seven of clubs", "five five",
         "eight of spades four of clubs seven of hearts"), start=1)),
    RealClip(_LIBRIVOX / "sense_and_sensibility_01_austen_64kb-0880.wav",
             "he was not an ill disposed young man"),
    RealClip(_LIBRIVOX / "sense_and_sensibility_01_austen_64kb-0930.wav",
             "he might even have been made amiable himself"),
    RealClip(_LIBRIVOX / "sense_and_sensibility_01_austen_64kb-0890.wav",
             "unless to be rather cold hearted and rather selfish is to be ill disposed"),
    RealClip(ALLISON / "sorry.wav", "sorry"),  # a sentence of the grammar that means nothing
    RealClip(ALLISON / "cancelled.wav", "cancelled"),
    RealClip(ALLISON / "hello-world.wav", "hello world"),
    RealClip(ALLISON / "goodbye.wav", "goodbye"),
    RealClip(ALLISON / "please-try-again.wav", "please try again"),
    RealClip(ALLISON / "one-moment-please.wav", "one moment please"),
    RealClip(ALLISON / "activated.wav", "activated"),
    RealClip(ALLISON / "transfer.wav", "transfer"),
)


def missing_clips() -> list[Path]:
    """The recordings that are not installed."""
    return [c.path for c in REAL_CLIPS if not c.path.is_file()]
