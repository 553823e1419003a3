"""`comanip trial`, `experiment`, `calibrate` and `sensitivity`: the paper's section V in
simulation, and the operator model's fit to it."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from comanip.cli.args import FINITE, POSITIVE_INT, POSITIVE_S, SEED
from comanip.cli.config import add_config_arg, config_overrides
from comanip.errors import ComanipError
from comanip.experiments.metrics import METHODS
from comanip.experiments.options import add_experiment_outputs, add_trial_outputs, trial_taps
from comanip.sim.workcell.config import SCENES


def _trial(args: argparse.Namespace) -> int:
    from comanip.experiments.config import trial_config
    from comanip.experiments.trial import run_trial

    voice = _voice(args)
    cfg = trial_config(args.scene, config_overrides(args), args.ply_timestep, args.config or "")
    result = run_trial(args.method, args.scene, args.seed, speech=args.speech,
                       voice=voice, faults=args.fault, taps=trial_taps(args, voice, cfg),
                       operator_config=cfg.operator, workcell_config=cfg.workcell,
                       safety_config=cfg.safety)
    data = result.to_json()
    if args.json:
        print(json.dumps(data))
    else:
        m = result.metrics
        verdict = "succeeded" if m.success else f"failed: {m.failure_reason}"
        time_s = "n/a" if m.time_s is None else f"{m.time_s:.1f} s"
        print(f"{args.method} / {args.scene} (seed {args.seed}) {verdict}; time {time_s}, "
              f"path {m.path_m:.2f} m, force mean {m.force_mean_n:.1f} N peak "
              f"{m.force_peak_n:.1f} N, {m.n_commands} commands; simulated {result.sim_s:.1f} s "
              f"in {result.wall_s:.1f} s ({result.real_time_factor:.2f}x real time; stepping "
              f"{result.stepping_real_time_factor:.2f}x)")
        extra = m.extra
        if extra.get("speech_utterances"):
            print(f"speech: {extra['speech_exact']:.0f}/{extra['speech_utterances']:.0f} "
                  f"utterances recognised exactly, {extra['speech_rejected']:.0f} not understood, "
                  f"{extra['speech_asked']:.0f} asked back; heard "
                  f"{extra['speech_delay_mean_s']:.2f} s (max {extra['speech_delay_max_s']:.2f} s)"
                  " after the end of speech")
        for f in result.faults:
            safe = "n/a" if f.time_to_safe_s is None else f"{f.time_to_safe_s:.3f} s"
            print(f"fault {f.name}@{f.t_s:g}: {f.safe_state} after {safe}; peak TCP "
                  f"{f.peak_tcp_speed_mps:.3f} m/s ({f.peak_speed_ratio:.2f} of the limit), "
                  f"{f.peak_tcp_accel_mps2:.1f} m/s^2, force {f.peak_force_n:.1f} N; ply "
                  f"{'held' if f.ply_held else 'DROPPED'}; "
                  f"{'recovered' if f.recovered else 'not recovered'}"
                  + (f" ({f.detail})" if f.detail else ""))
    return 0 if result.metrics.success else 1


def _fault_arg(text: str) -> Any:
    """argparse type of --fault: NAME@T_S, checked at once."""
    from comanip.experiments.faults import FaultError, parse_fault

    try:
        return parse_fault(text)
    except FaultError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _experiment(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from comanip.experiments.runner import run_experiment

    voice = _voice(args)
    overrides = config_overrides(args)
    bar = tqdm(total=len(args.methods) * len(args.scenes) * args.reps, unit="trial",
               desc="experiment", file=sys.stderr)

    def progress(result, done: int, total: int) -> None:
        m = result.metrics
        bar.set_postfix_str(f"{m.method}/{m.scene}: "
                            + (f"{m.time_s:.1f} s" if m.success else "FAILED"))
        bar.update(1)

    try:
        summary = run_experiment(args.methods, args.scenes, args.reps, args.jobs, args.out,
                                 args.seed, progress, speech=args.speech, voice=voice,
                                 record_dir=args.record, executor=args.executor,
                                 address=args.address, ply_timestep=args.ply_timestep,
                                 overrides=overrides)
    finally:
        bar.close()
    failed = [t for t in summary["trials"] if not t["success"]]
    run = summary["run"]
    if args.json:
        print(json.dumps({"succeeded": len(summary["trials"]) - len(failed), **summary}))
    else:
        print(f"{len(summary['trials']) - len(failed)}/{len(summary['trials'])} trials "
              f"succeeded in {run['wall_time_s']:.0f} s wall ({run['real_time_factor']}x real "
              f"time per process, stepping {run['stepping_real_time_factor']}x); "
              f"report: {summary['paths']['report']}")
    return 0 if not failed else 1


def _calibrate(args: argparse.Namespace) -> int:
    import shlex
    from pathlib import Path

    from comanip.experiments.calibrate import (
        calibrate,
        fitted_yaml,
        load_calibration_spec,
        main_progress,
    )

    out = Path(args.out)
    if out.is_dir():
        raise ComanipError(f"--out {out} is a folder; give the YAML file to write")
    spec = load_calibration_spec(args.spec) if args.spec else load_calibration_spec()
    result = calibrate(args.cells, spec, jobs=args.jobs, seed=args.seed,
                       progress=None if args.json else main_progress)
    command = "comanip calibrate " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    text = fitted_yaml(result, spec, command)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    if args.json:
        print(json.dumps({"values": result.values, "evaluations": len(result.evaluations),
                          "out": str(out)}))
    else:
        print(text, end="")
    return 0


def _sensitivity(args: argparse.Namespace) -> int:
    from comanip.experiments.sensitivity import register_progress, run_sensitivity

    data = run_sensitivity(args.out, args.scene, args.jobs, args.seed,
                           progress=None if args.json else register_progress("sensitivity"))
    if args.json:
        print(json.dumps(data))
    else:
        held = sum(r["ranking_holds"] for r in data["rows"])
        print(f"baseline ranking {' < '.join(data['baseline_ranking'])}; it survives {held} "
              f"of {len(data['rows'])} range ends; report: {args.out}/sensitivity.md")
    return 0


def _voice(args: argparse.Namespace) -> Any:
    """The simulated person's voice (audio speech only)."""
    if args.speech != "audio":
        return None
    from comanip.perception.speech.inloop import VoiceConfig

    return VoiceConfig(voice=args.voice, snr_db=args.snr,
                       noise_suppression=args.noise_suppression)


def _speech_args(p: argparse.ArgumentParser) -> None:
    from comanip.cli.speech import add_noise_suppression_arg
    from comanip.perception.speech.tts import DEFAULT_VOICE

    p.add_argument("--speech", choices=("typed", "audio"), default="typed",
                   help="typed: commands as text after a fixed delay (default); audio: "
                        "synthesised and recognised by the real recogniser")
    p.add_argument("--voice", default=DEFAULT_VOICE,
                   help="audio: espeak:VOICE@WPM, flite:VOICE@WPM or piper:MODEL.onnx")
    p.add_argument("--snr", type=FINITE, default=None, metavar="DB",
                   help="audio: noise at this signal-to-noise ratio (default: a quiet room)")
    add_noise_suppression_arg(p, help_prefix="audio: ")


def _jobs_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--jobs", type=POSITIVE_INT, default=2, metavar="N",
                   help="parallel processes, >= 1 (default 2)")


def _ply_timestep_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ply-timestep", type=POSITIVE_S, default=None, metavar="S",
                   help="step the ply's world at this period against the arm's 1 ms (co-"
                        "simulation, sim/cosim.py; 0.001: one world; default: the workcell "
                        "config)")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `trial` and `experiment`."""
    t = subparsers.add_parser("trial", help="one simulated co-manipulation trial",
                              description="One simulated co-manipulation trial: exits 0 when "
                              "the ply was placed and settled, 1 when the trial failed.")
    t.add_argument("--method", required=True, choices=METHODS)
    t.add_argument("--scene", default="no_obstacle", choices=SCENES)
    t.add_argument("--seed", type=SEED, default=0, help="the trial's seed, >= 0 (default 0)")
    t.add_argument("--json", action="store_true",
                   help="print the trial's metrics as one JSON object")
    _speech_args(t)
    t.add_argument("--fault", action="append", default=[], type=_fault_arg, metavar="NAME@T_S",
                   help="inject a fault at trial time T_S [s] (repeatable): camera_dropout, "
                        "wrist_jump, second_person, operator_lets_go, ply_snag, asr_garbage, "
                        "speech_engine_crash, torque_nan, stale_commands")
    _ply_timestep_arg(t)
    add_config_arg(t)
    add_trial_outputs(t)
    t.set_defaults(func=_trial)
    e = subparsers.add_parser("experiment", help="the paper's experiment: methods x scenes x reps",
                              description="The paper's experiment, methods x scenes x reps "
                              "trials: exits 0 when every trial succeeded, 1 when one failed. "
                              "Progress goes to stderr.")
    e.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    e.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES)
    e.add_argument("--reps", type=POSITIVE_INT, default=3, metavar="N",
                   help="trials of each method and scene, >= 1 (default 3)")
    _jobs_arg(e)
    e.add_argument("--out", default="results", metavar="DIR",
                   help="output folder of the report, its tables and figures (default results/)")
    e.add_argument("--seed", type=SEED, default=0, help="the first trial's seed, >= 0 (default 0)")
    e.add_argument("--json", action="store_true",
                   help='print one JSON object: {"succeeded": N, "trials": [...], "run": ..., '
                   '"paths": ...}')
    _speech_args(e)
    _ply_timestep_arg(e)
    add_config_arg(e)
    add_experiment_outputs(e)
    e.set_defaults(func=_experiment)
    c = subparsers.add_parser(
        "calibrate", help="fit the operator's pace parameters to the paper's times",
        description="Fit the simulated operator's pace parameters (config/calibration.yaml: "
        "one per method, each within its human range) to the paper's Table I times on the "
        "given cells, and write them as a --config file. Progress goes to stderr; the "
        "fitted file is printed too.")
    c.add_argument("--cells", nargs="+", default=["no_obstacle"], choices=SCENES,
                   help="the scene(s) whose cells are fitted (default no_obstacle); the "
                        "others are left to predict")
    c.add_argument("--out", required=True, metavar="FILE.yaml",
                   help="the YAML file of fitted values to write (`operator:` section)")
    c.add_argument("--seed", type=SEED, default=None,
                   help="the experiment's seed whose trials are fitted (default: the spec's)")
    _jobs_arg(c)
    c.add_argument("--spec", default=None, metavar="FILE.yaml",
                   help="what to fit (default: the packaged config/calibration.yaml)")
    c.add_argument("--json", action="store_true",
                   help='print one JSON object: {"values": ..., "evaluations": N, "out": ...}')
    c.set_defaults(func=_calibrate)
    v = subparsers.add_parser(
        "sensitivity", help="the methods' times over the operator's human ranges",
        description="Run every method at the fitted operator, then each fitted parameter at "
        "the ends of its human range (config/calibration.yaml), one trial each, and write "
        "sensitivity.json, sensitivity.md and sensitivity.png: how each method's time moves "
        "and whether the methods' ranking survives. Progress goes to stderr.")
    v.add_argument("--out", default="results", metavar="DIR",
                   help="output folder (default results/)")
    v.add_argument("--scene", default="no_obstacle", choices=SCENES)
    v.add_argument("--seed", type=SEED, default=0, help="the experiment seed, >= 0 (default 0)")
    _jobs_arg(v)
    v.add_argument("--json", action="store_true", help="print sensitivity.json's object")
    v.set_defaults(func=_sensitivity)
