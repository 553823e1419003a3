"""The grammar's character automaton and the token constraint built on it (no model needed)."""

from __future__ import annotations

import random

import pytest

from comanip.language.numbers import number_to_words
from comanip.language.parser import parse_command
from comanip.language.rules import canonical_phrases, example_phrases
from comanip.perception.speech.asr.constrained import TokenConstraint, command_automaton
from comanip.perception.speech.asr.moonshine import normalise


def _sentence(text: str) -> bool:
    a = command_automaton()
    state = a.walk(a.start, text)
    return state is not None and a.accepts(state)


def test_every_sentence_of_the_language_is_a_sentence_of_the_automaton() -> None:
    phrases = canonical_phrases() + example_phrases(random.Random(3), 300)
    assert len(phrases) > 400
    missing = [p for p in phrases if not _sentence(" " + p)]
    assert missing == []
    for answer in (" yes", " no", " confirm", " cancel", " thank you", " okay."):
        assert _sentence(answer), answer


@pytest.mark.parametrize("written", [
    " Move up 5 centimeters.", " move left 250 millimeters", " Go forward ten metres.",
    " Robot, stop!", " move up twenty-five centimeters", " go backward 2 cm",
    " Close the gripper.", " MOVE DOWN",
])
def test_what_a_transcriber_writes_is_accepted_and_means_the_command(written: str) -> None:
    assert _sentence(written)
    parse_command(normalise(written))  # raises where the words are no command


@pytest.mark.parametrize("text", [
    " move upp", " move up 1000 millimeters", " move up 0 millimeters", " go somewhere",
    " the weather is nice", " move up five", " stop stop stop stop", " move up,, five",
    "move up",  # a sentence starts after a separator, as the tokenizer writes it
])
def test_what_is_not_a_sentence_is_not_accepted(text: str) -> None:
    assert not _sentence(text)


def test_a_prefix_stays_alive_and_is_no_sentence() -> None:
    a = command_automaton()
    state = a.walk(a.start, " move up fi")
    assert state is not None and not a.accepts(state)
    assert a.walk(state, "x") is None


def test_tokens_are_allowed_only_where_they_continue_a_sentence() -> None:
    pieces = ["", " move", " mo", "ve", " up", " upp", " 5", " ", "5", " cent", "imeters", ".",
              " Move", " weather", "", " down"]
    eos = 14
    c = TokenConstraint(command_automaton(), pieces, eos)
    start = c.allowed(c.automaton.start)
    assert {pieces[i] for i in start} >= {" move", " mo", " Move", " "}
    assert not {" upp", " weather", " down", "ve", "5", "."} & {pieces[i] for i in start}
    assert eos not in start  # nothing said is no sentence
    after_move = c.allowed(start[1])
    assert {pieces[i] for i in after_move} >= {" up", " down", " ", " 5"}
    after_up = c.allowed(after_move[4])
    assert eos in after_up and 11 in after_up  # "move up" and "move up." are sentences
    assert after_up[eos] == -1


def test_normalise_writes_numbers_as_the_language_says_them() -> None:
    assert normalise("Move up 25 centimeters.") == "move up twenty five centimeters"
    assert normalise("Robot, go left 5-cm!") == "robot go left five cm"
    for n in (1, 13, 40, 101, 999):
        assert normalise(f"move up {n} millimeters") == (
            f"move up {number_to_words(n)} millimeters")
