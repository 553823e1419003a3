"""The command language, declared once as data: the parser, the JSGF grammar and the phrase lists
for a speech corpus are all derived from RULES below (the notation is `comanip.language.grammar`).

A new way of saying something is one more Form.
"""
from __future__ import annotations

import random
from collections.abc import Callable, Mapping
from fractions import Fraction
from typing import Any

from comanip.language import numbers
from comanip.language.commands import (
    DEFAULT_STEP_M,
    ApproachCommand,
    Axis,
    CloseToPickCommand,
    ComplianceAxisCommand,
    ComplianceMode,
    CompliancePresetCommand,
    ComplianceScope,
    ControllerCommand,
    ControllerName,
    Direction,
    EndHandGuidingCommand,
    GoBackCommand,
    GripperCommand,
    GripperState,
    HomeCommand,
    ListeningCommand,
    MoveCommand,
    PickPlyCommand,
    ResistCommand,
    ResistTarget,
    SpeedChange,
    SpeedCommand,
    StatusCommand,
    StiffnessChange,
    StopCommand,
    WristFollowingCommand,
)
from comanip.language.grammar import (
    Builtin,
    Form,
    GrammarError,
    Ref,
    Rule,
    canonical,
    parse_pattern,
    refs,
    sample,
    to_jsgf,
)


def _form(pattern: str, meaning: Callable[..., Any], spoken: bool = True) -> Form:
    """A form from a pattern string."""
    return Form(parse_pattern(pattern), meaning, spoken)


def _const(value: Any) -> Callable[[], Any]:
    """A meaning that ignores its (absent) slots."""
    return lambda: value


def _vocabulary(
    name: str, spoken: Mapping[Any, str], typed: Mapping[Any, str] | None = None
) -> Rule:
    """A rule whose forms each name one value; errors list the first spoken form of each."""
    forms = [_form(p, _const(v)) for v, p in spoken.items()]
    forms += [_form(p, _const(v), spoken=False) for v, p in (typed or {}).items()]
    expected = tuple(canonical(f.pattern, {})[0] for f in forms if f.spoken)
    return Rule(name, tuple(forms), expected)


def _move(direction: Direction, distance: Fraction | None = None) -> MoveCommand:
    """A MOVE; the distance is exact until this one conversion to float metres."""
    return MoveCommand(direction, DEFAULT_STEP_M if distance is None else float(distance))


def _only(**slots: Any) -> Any:
    """The value of the single slot of a form."""
    (value,) = slots.values()
    return value


_NUMBER_JSGF = (
    ("number", "<below_hundred> | (<one_to_nine> | a) hundred [[and] <below_hundred>]"),
    ("below_hundred", "<one_to_nine> | <ten_to_nineteen> | <tens> [<one_to_nine>]"),
    ("one_to_nine", " | ".join(numbers.ONES)),
    ("ten_to_nineteen", " | ".join(numbers.TEENS)),
    ("tens", " | ".join(numbers.TENS)),
)

NUMBER = Builtin(
    read=numbers.read_number,
    problem=numbers.number_problem,
    jsgf=_NUMBER_JSGF,
    sample=lambda rng: numbers.number_to_words(rng.randint(1, numbers.LARGEST)),
    canonical="twenty",
)

FEW = Builtin(
    read=numbers.read_one_to_nine,
    problem=lambda tokens, start: None,
    jsgf=(("few", "<one_to_nine>"),),
    sample=lambda rng: rng.choice(numbers.ONES),
    canonical="two",
)

_M = Fraction(1)
_CM = Fraction(1, 100)
_MM = Fraction(1, 1000)

SLOT_RULES: tuple[Rule, ...] = (
    _vocabulary(
        "direction",
        {
            Direction.UP: "up | upward | upwards",
            Direction.DOWN: "down | downward | downwards",
            Direction.LEFT: "left | to the left",
            Direction.RIGHT: "right | to the right",
            Direction.FORWARD: "forward | forwards",
            Direction.BACKWARD: "backward | backwards",
        },
    ),
    _vocabulary(
        "unit",
        {_MM: "millimeters | millimeter", _CM: "centimeters | centimeter"},
        typed={_MM: "mm | millimetre | millimetres", _CM: "cm | centimetre | centimetres"},
    ),
    _vocabulary("metre", {_M: "meters | meter"}, typed={_M: "m | metre | metres"}),
    Rule("number", expected=("a number from one to nine hundred ninety nine",), builtin=NUMBER),
    # Spoken metres count one to nine: an arm that reaches 0.86 m never moves ten metres,
    # and while the grammar let "twenty meters" be said, "twenty millimeters" from some
    # voices was heard as it (16 of 224 clean clips of two espeak-ng voices). Typed, any
    # number of metres parses, and the controller node says how far it goes at most.
    Rule("few", builtin=FEW),
    Rule(
        "distance",
        (
            _form(
                "<number> [<fraction>] <unit>",
                lambda number, unit, fraction=0: (number + fraction) * unit,
            ),
            _form("<few> [<fraction>] <metre>",
                  lambda few, metre, fraction=0: (few + fraction) * metre),
            _form("<number> [<fraction>] <metre>",
                  lambda number, metre, fraction=0: (number + fraction) * metre, spoken=False),
            _form("half a (<unit> | <metre>)", lambda **unit: _only(**unit) / 2),
            _form("a (<unit> | <metre>)", _only),
        ),
        expected=("a distance such as twenty centimeters",),
        canonical_forms=2,
    ),
    Rule("fraction", (_form("and a half", _const(Fraction(1, 2))),)),
    _vocabulary(
        "controller_name",
        {
            ControllerName.COMPLIANCE: "compliance | compliant | impedance",
            ControllerName.POSITION: "position",
        },
    ),
    _vocabulary(
        "compliance_mode",
        {
            ComplianceMode.XYZ: "x y z | translation | translations",
            ComplianceMode.ALL: "all [directions | axes] | everything",
            ComplianceMode.PLANE: "plane | the plane",
        },
        typed={ComplianceMode.XYZ: "xyz"},
    ),
    _vocabulary("allow", {True: "allow", False: "disallow"}),
    _vocabulary("scope", {ComplianceScope.ALSO: "also", ComplianceScope.ONLY: "only"}),
    _vocabulary("axis", {Axis.X: "x [axis]", Axis.Y: "y [axis]", Axis.Z: "z [axis]"}),
    _vocabulary("change", {StiffnessChange.MORE: "more", StiffnessChange.LESS: "less"}),
    _vocabulary(
        "resist_target",
        {
            ResistTarget.CURRENT: "current",
            ResistTarget.ALL: "all | everything",
            ResistTarget.X: "x [axis]",
            ResistTarget.Y: "y [axis]",
            ResistTarget.Z: "z [axis]",
            ResistTarget.ROT_X: "rotation [around | about] x",
            ResistTarget.ROT_Y: "rotation [around | about] y",
            ResistTarget.ROT_Z: "rotation [around | about] z",
        },
        typed={
            ResistTarget.ROT_X: "rot x",
            ResistTarget.ROT_Y: "rot y",
            ResistTarget.ROT_Z: "rot z",
        },
    ),
)

_GRIPPER_PART = "[the] (gripper | hand | tool)"
_OPEN, _CLOSE = GripperCommand(GripperState.OPEN), GripperCommand(GripperState.CLOSE)

# Each rule is one command kind; the first form of each is the paper's wording.
COMMAND_RULES: tuple[Rule, ...] = (
    Rule(
        "move",
        (
            _form("(move | go) <direction> [<distance>]", _move),
            _form("(move | go) <distance> <direction>", _move),
        ),
    ),
    Rule("home", (_form("(move | go) [to] home [position]", _const(HomeCommand())),)),
    Rule(
        "close_to_pick",
        (_form("(move | go) close to pick [position]", _const(CloseToPickCommand())),),
    ),
    Rule(
        "approach",
        (
            _form("approach", _const(ApproachCommand())),
            _form("start [the] approach", _const(ApproachCommand())),
            _form("follow [the] [predefined] trajectory", _const(ApproachCommand())),
        ),
    ),
    Rule(
        "stop",
        (
            _form("stop", _const(StopCommand())),
            _form("halt | freeze | stop moving | emergency stop", _const(StopCommand())),
            # Said in a hurry: "stop stop!" must stop, not be refused.
            _form("(stop | halt) (stop | halt) [stop | halt]", _const(StopCommand())),
        ),
    ),
    Rule(
        "gripper",
        (
            _form("tool open", _const(_OPEN)),
            _form("tool close", _const(_CLOSE)),
            _form(f"(open | release) {_GRIPPER_PART}", _const(_OPEN)),
            _form(f"close {_GRIPPER_PART}", _const(_CLOSE)),
        ),
    ),
    Rule(
        "controller",
        (
            _form(
                "(activate | switch to | use) [the] <controller_name> (controller | control)",
                lambda controller_name: ControllerCommand(controller_name),
            ),
        ),
    ),
    Rule(
        "wrist_following",
        (
            _form("activate wrist following", _const(WristFollowingCommand(True))),
            _form("deactivate wrist following", _const(WristFollowingCommand(False))),
            _form(
                "(start | enable) (wrist | hand) (following | tracking)",
                _const(WristFollowingCommand(True)),
            ),
            _form("follow (my (hand | wrist) | me)", _const(WristFollowingCommand(True))),
            _form(
                "(stop | disable) (wrist | hand) (following | tracking)",
                _const(WristFollowingCommand(False)),
            ),
            _form("stop following [my (hand | wrist) | me]", _const(WristFollowingCommand(False))),
        ),
    ),
    Rule(
        "compliance_preset",
        (
            _form(
                "allow compliance [in] <compliance_mode>",
                lambda compliance_mode: CompliancePresetCommand(compliance_mode),
            ),
            _form(
                "compliance [in] <compliance_mode>",
                lambda compliance_mode: CompliancePresetCommand(compliance_mode),
            ),
        ),
    ),
    Rule(
        "compliance_axis",
        (
            _form("<allow> compliance <scope> [in] <axis>", ComplianceAxisCommand),
            _form("<allow> compliance [in] <axis> <scope>", ComplianceAxisCommand),
        ),
    ),
    Rule(
        "resist",
        (
            _form(
                "resist <change> [in] <resist_target>",
                lambda change, resist_target: ResistCommand(change, resist_target),
            ),
            _form(
                "stiffer [in <resist_target>]",
                lambda resist_target=ResistTarget.CURRENT: ResistCommand(
                    StiffnessChange.MORE, resist_target
                ),
            ),
            _form(
                "softer [in <resist_target>]",
                lambda resist_target=ResistTarget.CURRENT: ResistCommand(
                    StiffnessChange.LESS, resist_target
                ),
            ),
            # No axis named: the axes that are compliant now (the paper's CURRENT).
            _form("resist <change>", lambda change: ResistCommand(change, ResistTarget.CURRENT)),
        ),
    ),
    Rule(
        "end_hand_guiding",
        (_form("(end | stop | finish) hand guiding", _const(EndHandGuidingCommand())),),
    ),
    Rule("pick_ply", (_form("pick [up] [the] ply", _const(PickPlyCommand())),)),
    Rule(
        "listening",
        (
            _form("stop listening", _const(ListeningCommand(False))),
            _form("(start | resume) listening", _const(ListeningCommand(True))),
        ),
    ),
    Rule(
        "speed",
        (
            _form(
                "go slower | move slower | slower | slow down",
                _const(SpeedCommand(SpeedChange.SLOWER)),
            ),
            _form(
                "go faster | move faster | faster | speed up",
                _const(SpeedCommand(SpeedChange.FASTER)),
            ),
        ),
    ),
    Rule(
        "status",
        (
            _form("status", _const(StatusCommand())),
            _form(
                "report [your] status | status report | what is your status",
                _const(StatusCommand()),
            ),
        ),
    ),
    Rule(
        "go_back",
        (
            _form("go back", _const(GoBackCommand())),
            _form(
                "go back to [the] (previous | last) (pose | position) | undo",
                _const(GoBackCommand()),
            ),
        ),
    ),
)

TOP = "order"
ORDER = Rule(
    TOP,
    tuple(Form(Ref(rule.name), _only) for rule in COMMAND_RULES),
    expected=("a command such as 'move up', 'open the gripper' or 'stop'",),
)
RULES: Mapping[str, Rule] = {rule.name: rule for rule in (ORDER, *COMMAND_RULES, *SLOT_RULES)}

# Said around commands and ignored by the parser wherever they occur.
FILLERS: tuple[str, ...] = ("can you", "could you", "would you", "please", "robot", "the", "a")
WRAPPER = parse_pattern(f"[robot] [can you | could you | would you] [please] <{TOP}> [please]")


def _check_language() -> None:
    """Fail at import when a pattern names a rule that does not exist."""
    for rule in RULES.values():
        for form in rule.forms:
            unknown = [name for name in refs(form.pattern) if name not in RULES]
            if unknown:
                raise GrammarError(f"rule <{rule.name}> refers to unknown rule(s) {unknown}")


_check_language()


# --- derived: grammar, canonical phrases, examples ---------------------------------------------


def jsgf_grammar(typed: bool = False) -> str:
    """The speech grammar in JSGF for pocketsphinx; its public rule is <command>. `typed`
    adds the forms that are only typed ("cm", "metres", any number of metres): a
    transcriber writes them too."""
    lines = ["#JSGF V1.0;", "", "grammar comanip;", "", f"public <command> = {to_jsgf(WRAPPER)};"]
    for rule in RULES.values():
        if rule.builtin is not None:
            lines += [f"<{name}> = {expansion};" for name, expansion in rule.builtin.jsgf]
        else:
            spoken = " | ".join(to_jsgf(f.pattern) for f in rule.forms if f.spoken or typed)
            lines.append(f"<{rule.name}> = {spoken};")
    return "\n".join(lines) + "\n"


def canonical_phrases() -> list[str]:
    """Every command form in its plain wording, with every slot value (for a speech corpus)."""
    return list(dict.fromkeys(canonical(Ref(TOP), RULES)))


def example_phrases(rng: random.Random, n: int) -> list[str]:
    """n random phrases of the spoken grammar, each command kind equally likely."""
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    return [sample(WRAPPER, RULES, rng, 0.15) for _ in range(n)]
