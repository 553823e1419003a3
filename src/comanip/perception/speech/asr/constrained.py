"""The speech grammar as a character automaton, and the tokens that continue a sentence of it.

A neural decoder writes subword tokens ("▁Move", "▁up", "▁", "5", "."), so the grammar is
compiled to characters, not words: whatever way the model splits a sentence, a token is
allowed where its characters continue some sentence of the language. The automaton comes
from the recogniser's JSGF (`speech_jsgf`: the command language's single declaration, plus
answers and chatter) with the forms that are only typed, since a transcriber writes them
("5 cm", "ten metres"), and the surface forms of writing: any letter case, numbers as
digits, a comma after a word, a hyphen between words, a full stop at the end.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from functools import cache

from comanip.language.grammar import Alt, Expr, GrammarError, Opt, Phrase, Ref, Seq, parse_pattern
from comanip.language.numbers import LARGEST
from comanip.perception.speech.grammar import TOP_RULE, speech_jsgf

_RULE = re.compile(r"^(?:public\s+)?<([a-z_]+)>\s*=\s*(.*);\s*$")
# Numbers a transcriber may write as digits: the rule and the largest value it takes.
_DIGIT_RULES = {"number": LARGEST, "one_to_nine": 9}
_END_MARKS = ".!?,"


class _Nfa:
    """A character NFA built Thompson-style: transitions, epsilon moves, one accept state."""

    def __init__(self, rules: Mapping[str, Expr]) -> None:
        self.rules = rules
        self.moves: list[dict[str, set[int]]] = []
        self.eps: list[set[int]] = []
        self.start = self.new()
        end = self.build(Ref(TOP_RULE), self.start, ())
        self.accept = self.new()
        self.eps[end].add(self.accept)
        marked = self.new()
        for mark in _END_MARKS:
            self.add(end, mark, marked)
        self.eps[marked].add(self.accept)

    def new(self) -> int:
        self.moves.append({})
        self.eps.append(set())
        return len(self.moves) - 1

    def add(self, a: int, char: str, b: int) -> None:
        self.moves[a].setdefault(char, set()).add(b)

    def chars(self, a: int, text: str) -> int:
        for char in text:
            b = self.new()
            self.add(a, char, b)
            a = b
        return a

    def word(self, a: int, text: str) -> int:
        """A word after a separator: a space, a hyphen, or a comma and a space."""
        b, comma = self.new(), self.new()
        self.add(a, " ", b)
        self.add(a, "-", b)
        self.add(a, ",", comma)
        self.add(comma, " ", b)
        return self.chars(b, text)

    def build(self, expr: Expr, a: int, path: tuple[str, ...]) -> int:
        if isinstance(expr, Phrase):
            for w in expr.words:
                a = self.word(a, w)
            return a
        if isinstance(expr, Seq):
            for item in expr.items:
                a = self.build(item, a, path)
            return a
        if isinstance(expr, Opt):
            b = self.build(expr.item, a, path)
            self.eps[a].add(b)
            return b
        if isinstance(expr, Alt):
            end = self.new()
            for option in expr.options:
                self.eps[self.build(option, a, path)].add(end)
            return end
        if expr.name in path:
            raise GrammarError(f"rule <{expr.name}> is recursive: {' > '.join(path)}")
        if expr.name not in self.rules:
            raise GrammarError(f"the speech grammar has no rule <{expr.name}>")
        end = self.build(self.rules[expr.name], a, (*path, expr.name))
        if expr.name in _DIGIT_RULES:  # the same number written in digits, as a trie
            self.eps[self.digits(self.word(a, ""), _DIGIT_RULES[expr.name])].add(end)
        return end

    def digits(self, a: int, largest: int) -> int:
        """1..largest in digits from state a (shared prefixes share states)."""
        end, nodes = self.new(), {"": a}
        for n in range(1, largest + 1):
            text = str(n)
            for k in range(1, len(text) + 1):
                if text[:k] not in nodes:
                    nodes[text[:k]] = self.new()
                    self.add(nodes[text[:k - 1]], text[k - 1], nodes[text[:k]])
            self.eps[nodes[text]].add(end)
        return end


def grammar_rules(jsgf: str) -> dict[str, Expr]:
    """The rules of a JSGF grammar as expressions."""
    rules = {}
    for line in jsgf.splitlines():
        match = _RULE.match(line.strip())
        if match:
            rules[match.group(1)] = parse_pattern(match.group(2))
    return rules


class GrammarAutomaton:
    """A lazily determinised character automaton of the speech grammar (lower case)."""

    def __init__(self, jsgf: str | None = None) -> None:
        self._nfa = _Nfa(grammar_rules(jsgf or speech_jsgf(typed=True)))
        self._ids: dict[frozenset[int], int] = {}
        self._sets: list[frozenset[int]] = []
        self._next: list[dict[str, int | None]] = []
        self.start = self._state(frozenset({self._nfa.start}))

    def _closure(self, states: set[int]) -> frozenset[int]:
        todo, seen = list(states), set(states)
        while todo:
            for b in self._nfa.eps[todo.pop()]:
                if b not in seen:
                    seen.add(b)
                    todo.append(b)
        return frozenset(seen)

    def _state(self, states: frozenset[int]) -> int:
        closed = self._closure(set(states))
        if closed not in self._ids:
            self._ids[closed] = len(self._sets)
            self._sets.append(closed)
            self._next.append({})
        return self._ids[closed]

    def step(self, state: int, char: str) -> int | None:
        """The state after one character, or None where no sentence goes on with it."""
        nxt = self._next[state]
        if not nxt:  # every character's targets, in one pass over the NFA states
            targets: dict[str, set[int]] = {}
            for a in self._sets[state]:
                for c, bs in self._nfa.moves[a].items():
                    targets.setdefault(c, set()).update(bs)
            nxt.update({c: self._state(frozenset(bs)) for c, bs in targets.items()})
            nxt[""] = None  # marks the map as built
        return nxt.get(char)

    def walk(self, state: int | None, text: str) -> int | None:
        """The state after a string (case-insensitive), or None."""
        for char in text.lower():
            if state is None:
                return None
            state = self.step(state, char)
        return state

    def accepts(self, state: int) -> bool:
        """Whether a whole sentence ends here."""
        return self._nfa.accept in self._sets[state]


class _Node:
    """A node of the vocabulary's character trie: the tokens that end here, and what follows."""

    __slots__ = ("children", "tokens")

    def __init__(self) -> None:
        self.children: dict[str, _Node] = {}
        self.tokens: list[int] = []


class TokenConstraint:
    """Which tokens of a vocabulary continue a sentence of the grammar from a state.

    `pieces[i]` is token i's text ("" for tokens never allowed, such as control and byte
    tokens); `eos` is the end-of-text token, allowed where a whole sentence ends. The
    vocabulary is held as a character trie and walked together with the automaton, so only
    prefixes that stay inside the language are visited; each state's answer is cached.
    """

    def __init__(self, automaton: GrammarAutomaton, pieces: Sequence[str], eos: int) -> None:
        self.automaton, self.eos = automaton, eos
        self._trie = _Node()
        for i, piece in enumerate(pieces):
            if not piece:
                continue
            node = self._trie
            for char in piece.lower():
                node = node.children.setdefault(char, _Node())
            node.tokens.append(i)
        self._allowed: dict[int, dict[int, int]] = {}

    def allowed(self, state: int) -> dict[int, int]:
        """token -> the state after it, for every token allowed at `state` (EOS: -1)."""
        if state in self._allowed:
            return self._allowed[state]
        out: dict[int, int] = {}
        todo: list[tuple[_Node, int]] = [(self._trie, state)]
        while todo:
            node, s = todo.pop()
            out.update(dict.fromkeys(node.tokens, s))
            for char, child in node.children.items():
                nxt = self.automaton.step(s, char)
                if nxt is not None:
                    todo.append((child, nxt))
        if self.automaton.accepts(state):
            out[self.eos] = -1
        self._allowed[state] = out
        return out


@cache
def command_automaton() -> GrammarAutomaton:
    """The automaton of the recogniser's grammar (built once a process)."""
    return GrammarAutomaton()
