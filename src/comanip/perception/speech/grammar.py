"""The recogniser's grammar: the command language's JSGF, plus yes/no answers to a question.

Commands come only from `comanip.language.rules`, so a new way of saying something is
added there once. The answers are the dialogue's own words ("did you say ...? say yes"):
they are not commands and never reach the controller node by themselves.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from comanip.language.commands import Command
from comanip.language.grammar import GrammarError, Opt, Phrase
from comanip.language.parser import CommandParseError, parse_command
from comanip.language.rules import WRAPPER, jsgf_grammar

ANSWERS: dict[str, bool] = {"yes": True, "confirm": True, "no": False, "cancel": False}
# Words said to a robot that are not commands. In the grammar they give the search somewhere
# to put them: without, "please" alone is heard as "freeze", confidently.
# Short ones ("um", "hello") took short commands from some voices ("move up" -> "hello").
CHATTER: tuple[str, ...] = ("please", "thanks", "thank you", "okay", "sorry")
TOP_RULE = "utterance"
# Second pronunciations the dictionary lacks (word(n), ARPAbet): the British "zed".
PRONUNCIATIONS: tuple[tuple[str, str], ...] = (("z(2)", "Z EH D"),)

# The language lets a command start with "robot"; that word doubles as the wake word.
WAKE_WORD = "robot"
if WRAPPER.items[0] != Opt(Phrase((WAKE_WORD,))):  # type: ignore[union-attr]
    raise GrammarError(f"the command wrapper no longer starts with [{WAKE_WORD}]")

_PUBLIC = re.compile(r"^public <command> = ", re.MULTILINE)
_RULE = re.compile(r"^(?:public\s+)?<[a-z_]+>\s*=\s*(.*);\s*$")


def speech_jsgf(typed: bool = False) -> str:
    """The JSGF grammar the recogniser searches; its public rule is <utterance>. `typed`:
    with the typed-only forms (see `jsgf_grammar`)."""
    text = jsgf_grammar(typed)
    if len(_PUBLIC.findall(text)) != 1:
        raise GrammarError("the language's JSGF no longer has one 'public <command> = ' rule")
    answers, chatter = " | ".join(ANSWERS), " | ".join(CHATTER)
    head = (f"public <{TOP_RULE}> = <command> | <answer> | <chatter>;\n"
            f"<answer> = {answers};\n<chatter> = {chatter};\n")
    body = _PUBLIC.sub("<command> = ", text)
    at = body.index("<command> = ")
    return body[:at] + head + body[at:]


def grammar_words(jsgf: str) -> list[str]:
    """Every word a JSGF grammar can produce, sorted."""
    words: set[str] = set()
    for line in jsgf.splitlines():
        match = _RULE.match(line.strip())
        if match:
            words.update(re.findall(r"[a-z]+", re.sub(r"<[a-z_]+>", " ", match.group(1))))
    return sorted(words)


def missing_words(words: Iterable[str], lookup: Callable[[str], str | None]) -> list[str]:
    """The words that a pronunciation dictionary (lookup: word -> phones or None) lacks."""
    return [w for w in words if not lookup(w)]


@dataclass(frozen=True)
class Meaning:
    """What a recognised sentence means: a command, an answer, or neither (with why)."""

    command: Command | None = None
    answer: bool | None = None
    wake: bool = False  # said with the wake word first
    error: str = ""


def interpret(text: str) -> Meaning:
    """Check a whole hypothesis against the language: a partial path is not a sentence."""
    words = text.split()
    wake = bool(words) and words[0] == WAKE_WORD
    if " ".join(words) in ANSWERS:
        return Meaning(answer=ANSWERS[" ".join(words)])
    if " ".join(words) in CHATTER:
        return Meaning(error=f"{text!r} is not said to the robot")
    try:
        return Meaning(command=parse_command(text), wake=wake)
    except CommandParseError as exc:
        return Meaning(wake=wake, error=str(exc))
