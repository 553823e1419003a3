"""Every subcommand follows the CLI convention of `comanip --help`: bad input exits 2 with one
line on stderr (and {"error": ...} on stdout with --json), and what reports something prints
exactly one JSON document with --json (one a line where it streams).

The bad-input cases are derived from the argparse tree: every subcommand, each option with
choices (an unknown one), each checked number (one out of its range), each input path (one
that is not there), an unknown option, and an unknown subcommand under each group: a new
subcommand or flag is covered without a line here. They are all refused while parsing, so
no handler runs (a guard fails the test if one does).

The reporting commands run with --json on their cheapest valid input; a new one fails the
test until it is run there too. The heavy ones
(trial, experiment, listen, node: whole trials, a microphone, three processes) are checked
on bad input only, here and on the error they find before any work (a fault that does not
apply, a microphone that is not there); their --json output is tested beside their code
(tests/experiments, tests/transport).
"""

from __future__ import annotations

import argparse
import io
import json
import math
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import comanip.cli as cli
from comanip.cli.args import InputPath, Number

DATA = Path(__file__).parent.parent / "data"
PARSER = cli.build_parser()
LEAVES = dict(cli.leaf_parsers(PARSER))

# Subcommands without a report to give as JSON, and why.
NOT_REPORTING = {
    "comanip view": "an interactive window",
    "comanip command grammar": "prints the JSGF grammar itself",
}
# Reporting subcommands checked on bad input only (see the module docstring).
HEAVY = {"comanip trial", "comanip experiment", "comanip listen", "comanip node",
         "comanip calibrate", "comanip sensitivity"}
STREAMING = {"comanip vision track", "comanip listen", "comanip node"}


def run(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    """Exit status, stdout and stderr of `comanip ARGV`, in this process."""
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def json_option(parser: argparse.ArgumentParser) -> bool:
    """Whether the subcommand has --json."""
    return any("--json" in a.option_strings for a in parser._actions)


def wants_json(parser: argparse.ArgumentParser, argv: list[str]) -> bool:
    """Whether the convention asks for a JSON error (--json, or a flag implying it)."""
    flags = getattr(parser, "json_flags", ("--json",))
    return any(a == f for a in argv for f in flags)


# --- argv from the tree ---------------------------------------------------------------------


def _value(action: argparse.Action, tmp: Path) -> str:
    """A value the action accepts."""
    if action.choices is not None:
        return str(next(iter(action.choices)))
    kind = action.type
    if isinstance(kind, InputPath):
        if kind.special:
            return kind.special[0]
        return str(tmp if kind.kind == "folder" else tmp / "exists.txt")
    if isinstance(kind, Number):
        low = 1 if kind.low is None else kind.low + 1 if kind.low_open else kind.low
        return str(kind.kind(low))
    return "stop"


def _chosen(parser: argparse.ArgumentParser) -> set[int]:
    """The member of each required mutually exclusive group that a base argv gives."""
    chosen = set()
    for group in parser._mutually_exclusive_groups:
        if group.required:
            members = group._group_actions
            positional = [a for a in members if not a.option_strings]
            chosen.add(id((positional or members)[0]))
    return chosen


def base_argv(prog: str, parser: argparse.ArgumentParser, tmp: Path,
              override: tuple[argparse.Action, str] | None = None) -> list[str]:
    """The subcommand with its required arguments (one replaced by `override`)."""
    chosen = _chosen(parser)
    positional, options = [], []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction | argparse._HelpAction):
            continue
        value = override[1] if override and override[0] is action else _value(action, tmp)
        if not action.option_strings:
            if action.nargs not in ("?", "*") or id(action) in chosen:
                positional.append(value)
        elif action.required or id(action) in chosen:
            options += [action.option_strings[0], value]
    return [*prog.split()[1:], *positional, *options]


def _outside(action: argparse.Action) -> str | None:
    """A value the action refuses: an unknown choice, a number out of range, a missing path."""
    if action.choices is not None:
        choices = list(action.choices)
        ints = all(isinstance(c, int) for c in choices)
        return str(max(choices) + 1) if ints else "no-such-choice"
    if isinstance(action.type, Number):
        return action.type.outside()
    if isinstance(action.type, InputPath):
        return "/nonexistent/comanip/input"
    return None


def bad_cases(tmp: Path) -> Iterator[tuple[str, argparse.ArgumentParser, list[str]]]:
    """(prog, parser that refuses it, argv) of every bad input the tree suggests."""
    for prog, parser in LEAVES.items():
        yield prog, parser, [*base_argv(prog, parser, tmp), "--no-such-flag"]
        for action in parser._actions:
            bad = _outside(action)
            if bad is None or isinstance(action, argparse._SubParsersAction):
                continue
            if action.option_strings:
                yield prog, parser, [*base_argv(prog, parser, tmp), action.option_strings[0], bad]
            else:
                yield prog, parser, base_argv(prog, parser, tmp, (action, bad))
    groups = [PARSER] + [p for p in _parsers(PARSER) if p.prog not in LEAVES]
    for group in {id(g): g for g in groups}.values():
        yield group.prog, group, [*group.prog.split()[1:], "no-such-command"]


def _parsers(parser: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    """Every parser below parser."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield sub
                yield from _parsers(sub)


@pytest.fixture
def parse_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """main's parser, with every handler failing the test: bad input must stop at parsing."""
    build = cli.build_parser

    def guarded() -> argparse.ArgumentParser:
        parser = build()
        for prog, leaf in cli.leaf_parsers(parser):
            leaf.set_defaults(func=lambda args, prog=prog: pytest.fail(f"{prog} ran"))
        return parser

    monkeypatch.setattr(cli, "build_parser", guarded)


# --- the tests ----------------------------------------------------------------------------


def test_the_convention_is_in_the_top_level_help(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, ["--help"])
    assert code == 0
    assert "exit status  0 success; 1 a negative result" in out and '{"error": "message"}' in out


def test_every_subcommand_is_classified() -> None:
    reporting = {prog for prog, p in LEAVES.items() if json_option(p)}
    assert set(LEAVES) == reporting | set(NOT_REPORTING), "a subcommand without --json"
    assert len(LEAVES) >= 15
    assert HEAVY <= reporting and STREAMING <= reporting


def test_every_number_states_its_range() -> None:
    loose = [(prog, a.option_strings or a.dest) for prog, p in LEAVES.items()
             for a in p._actions if a.type in (int, float) and a.choices is None]
    assert loose == []


def _options(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    """The parser's options by each of their names."""
    return {name: a for a in parser._actions for name in a.option_strings}


def test_one_name_for_one_thing() -> None:
    pose = {prog: {n: (a.dest, a.default, a.choices, repr(a.type)) for n, a in
                   _options(p).items() if n.startswith("--pose-")}
            for prog, p in LEAVES.items() if any(n.startswith("--pose-") for n in _options(p))}
    assert set(pose) == {"comanip vision detect", "comanip vision track", "comanip node"}
    # The model's five flags everywhere; the region's two where frames are tracked.
    model = pose["comanip vision detect"]
    assert len(model) == 5 and all(flags.items() >= model.items() for flags in pose.values())
    assert pose["comanip vision track"] == pose["comanip node"] and set(
        pose["comanip node"]) - set(model) == {"--pose-roi", "--pose-acquire-imgsz"}
    for prog, parser in LEAVES.items():
        options = _options(parser)
        if "--out" in options:  # an output path of the kind its help names
            assert any(k in options["--out"].help for k in ("file", "folder")), prog
        if "--record" in options:  # a file for one run, a folder for many
            help_ = options["--record"].help
            many = prog == "comanip experiment"
            assert ("the folder" if many else "this one") in help_, prog
            assert (options["--record"].metavar == "DIR") == many, prog


def test_bad_input_exits_2_with_one_line_and_a_json_error(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], parse_only: None) -> None:
    (tmp_path / "exists.txt").write_text("stop\n")
    cases = list(bad_cases(tmp_path))
    assert len(cases) > 90
    for prog, parser, argv in cases:
        variants = [argv, [*argv, "--json"]] if json_option(parser) else [argv]
        for args in variants:
            code, out, err = run(capsys, args)
            assert code == 2, (args, out, err)
            lines = err.splitlines()
            assert len(lines) == 1 and lines[0].startswith(f"{prog}: "), (args, err)
            if wants_json(parser, args):
                assert json.loads(out) == {"error": lines[0][len(prog) + 2:]}, (args, out)
            else:
                assert out == "", (args, out)


def test_no_subcommand_and_a_group_without_its_action(
        capsys: pytest.CaptureFixture[str], parse_only: None) -> None:
    for argv, prog in (([], "comanip"), (["vision", "--json"], "comanip vision")):
        code, out, err = run(capsys, argv)
        assert code == 2 and err.startswith(f"{prog}: the following arguments are required")
        assert len(err.splitlines()) == 1 and ("--json" not in argv or json.loads(out)["error"])


def _error(capsys: pytest.CaptureFixture[str], argv: list[str], prog: str) -> str:
    """The JSON error of a run that fails at run time (after parsing), checked."""
    code, out, err = run(capsys, [*argv, "--json"])
    assert code == 2, (argv, out, err)
    line = err.splitlines()[-1]  # a library may warn before it
    assert line.startswith(f"{prog}: ")
    assert json.loads(out.splitlines()[-1]) == {"error": line[len(prog) + 2:]}
    code, out, err = run(capsys, argv)
    assert code == 2 and err.splitlines()[-1] == line and out == ""
    return line


def test_errors_found_at_run_time_share_the_handler(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not mcap")
    script = tmp_path / "script.txt"
    script.write_text("move up\nsoon move up\n")
    samples = tmp_path / "samples.json"
    samples.write_text('{"samples": []}')
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert "needs a display" in run(capsys, ["view"])[2]
    for argv, prog, says in (
        (["replay", str(junk)], "comanip replay", "MCAP"),
        (["vision", "calibrate", str(samples), "--out", str(tmp_path / "c.json")],
         "comanip vision calibrate", "pose pairs"),
        (["vision", "record", "--out", str(tmp_path / "seq"), "--frames", "1"],
         "comanip vision record", "RealSense"),
        (["node", "perception", "--mic"], "comanip node", "--clock wall"),
        (["listen", "--device", "no such microphone"], "comanip listen", "microphone"),
        (["trial", "--method", "voice", "--fault", "wrist_jump@3"], "comanip trial",
         "does not apply"),
    ):
        assert says.lower() in _error(capsys, argv, prog).lower()
    # A console script's output is JSON anyway, so are its errors.
    code, out, err = run(capsys, ["console", "--script", str(script)])
    assert code == 2 and "line 2" in json.loads(out)["error"] and len(err.splitlines()) == 1


def _one_document(out: str) -> Any:
    """stdout as exactly one JSON document."""
    return json.loads(out)


def _lines(out: str) -> list[Any]:
    """stdout as one JSON document a line."""
    return [json.loads(line) for line in out.splitlines()]


def test_reporting_subcommands_print_one_json_document(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    done = set()

    def check(argv: list[str], streams: bool = False, status: int = 0) -> Any:
        code, out, err = run(capsys, [*argv, "--json"])
        assert code == status, (argv, out, err)
        done.add(" ".join(["comanip", *argv[:2]]) if argv[0] in ("command", "speech", "vision")
                 else f"comanip {argv[0]}")
        return _lines(out) if streams else _one_document(out)

    assert check(["sim", "--seconds", "0.01"])["sim_s"] == pytest.approx(0.01)
    assert check(["command", "parse", "resist more"])["command"]["target"] == "current"
    texts = tmp_path / "said.txt"
    texts.write_text("stop\nbanana\n")
    assert len(check(["command", "parse", "--file", str(texts)], streams=True)) == 2
    script = tmp_path / "script.txt"
    script.write_text("status\n")
    assert check(["console", "--script", str(script)])["mode"]["controller"] == "position"
    monkeypatch.setattr("sys.stdin", io.StringIO("status\n"))
    said = check(["console"], streams=True)
    assert said[-1]["controller"] == "position" and "reply" in said[0]

    samples = tmp_path / "samples.json"
    samples.write_text(json.dumps({"samples": _calibration_samples()}))
    report = check(["vision", "calibrate", str(samples), "--out", str(tmp_path / "cam.json")])
    assert report["rms_position_mm"] < 1e-3

    recording = tmp_path / "session.mcap"
    if _record_session(recording):
        assert check(["replay", str(recording)])["identical"]
    else:
        done.add("comanip replay")

    wav = tmp_path / "stop.wav"
    if shutil.which("espeak-ng") and _available("pocketsphinx"):
        spoken = check(["speech", "say", "stop", "--out", str(wav)])
        assert spoken["out"] == str(wav) and spoken["seconds"] > 0.2
        assert check(["speech", "recognize", str(wav)])["command"] == {"action": "stop"}
    else:
        done |= {"comanip speech say", "comanip speech recognize"}

    if _available("onnxruntime") and _available("cv2"):
        found = check(["vision", "detect", str(DATA / "vision" / "zidane.jpg")])
        assert len(found["persons"]) >= 2
        frames = check(["vision", "track", "--source", "sim", "--seconds", "0.2"], streams=True)
        assert "summary" in frames[-1] and all(math.isfinite(f["stamp"]) for f in frames[:-1])
    else:
        done |= {"comanip vision detect", "comanip vision track"}
    done.add("comanip vision record")  # needs a RealSense: its error is checked above

    reporting = {prog for prog, p in LEAVES.items() if json_option(p)}
    assert reporting - HEAVY - done == set(), "a reporting subcommand is not run here"


def _available(module: str) -> bool:
    """Whether a module can be imported."""
    import importlib.util

    return importlib.util.find_spec(module) is not None


def _calibration_samples() -> list[dict[str, Any]]:
    """Eight exact eye-to-hand samples of a known camera pose."""
    import numpy as np

    from comanip.core.spatial import (
        pos_quat_from_transform,
        quat_from_rotation_vector,
        transform_from_pos_quat,
    )

    base_camera = transform_from_pos_quat([-0.3, -1.2, 1.0],
                                          quat_from_rotation_vector([2.0, -0.5, 0.3]))
    flange_marker = transform_from_pos_quat([0.0, 0.05, 0.03],
                                            quat_from_rotation_vector([0.1, 0.2, -0.3]))
    rng = np.random.default_rng(0)

    def pose(t: Any) -> dict[str, Any]:
        p, q = pos_quat_from_transform(t)
        return {"position_m": p.tolist(), "quat_xyzw": q.tolist()}

    out = []
    for _ in range(8):
        bf = transform_from_pos_quat(rng.uniform([0.3, -0.5, 0.2], [0.7, 0.2, 0.6]),
                                     quat_from_rotation_vector(rng.normal(0, 0.8, 3)))
        out.append({"base_flange": pose(bf),
                    "camera_marker": pose(np.linalg.inv(base_camera) @ bf @ flange_marker)})
    return out


def _record_session(path: Path) -> bool:
    """A short session recording (what `node coordinator --record` writes); False without
    the record extra."""
    if not _available("mcap"):
        return False
    from comanip.core.bus import LocalBus
    from comanip.recording.mcap import McapRecorder
    from comanip.recording.tap import NodeTap
    from comanip.sim.session import simulated_session

    loop, node = simulated_session()
    bus = LocalBus()
    recorder = McapRecorder(path, lambda: loop.time, {"kind": "session", "world": "robot"})
    recorder.attach(bus)
    NodeTap(bus).attach(loop, node)
    node.submit("status")
    loop.run_until(lambda: not node.busy, 1.0)
    loop.run_for(0.05)
    recorder.close()
    return True
