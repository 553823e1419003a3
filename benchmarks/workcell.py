"""Microseconds per 1 kHz physics step of the workcell, for each solver setting tried.

Two phases, each timed per step: `carry` (the ply held by gripper and hands, lifted 0.3 m
and swinging, no contacts) and `drape` (gripper at the placement point, hands lowered beyond
the mold: the ply lies on the mold and the table). Run with the placeholder gripper and,
when robot/assets/fr3.xml exists, with the FR3 and a joint PD torque law in the loop through
mj_step1 / mj_step2. One core: run it with nothing else busy.

    .venv/bin/python benchmarks/workcell.py [--quick] [--only NAME ...]
    .venv/bin/python benchmarks/workcell.py --trials [METHOD ...] [--scenes SCENE ...]

Measured (MuJoCo 4.0.1, 2-core x86 VM, one core busy, 3000 steps per phase); us per step
including the PD between mj_step1 and mj_step2; the placeholder rows are 50-90 us less:

    FR3+PD  setting                  carry  p95  drape  p95  strain c/d %  mold con  RT c|d
    brief: CG tol 1e-6                 687  888   1386 1692  0.063/0.052        56  1.46|0.72
    brief + Newton                    1061 1274   1672 2011  0.063/0.052        56  0.94|0.60
    brief + plane table                661  855   1249 1554  0.066/0.052        60  1.51|0.80
    brief + libccd                     677  853   1035 1619  0.063/0.048        42  1.48|0.97
    plane+libccd tol 1e-6              689  873    980 1478  0.063/0.047        35  1.45|1.02
    plane+libccd tol 1e-5              620  789    918 1423  0.066/0.046        34  1.61|1.09
    YAML defaults (tol 1e-4)           608  748    840 1182  0.063/0.043        32  1.65|1.19
    tol 1e-3                           593  696    846 1060  0.063/0.046        31  1.69|1.18
    elliptic cone                      604  708    935 1189  0.061/0.101        60  1.66|1.07
    radius 1 mm                        594  670    818 1086  0.065/0.095        25  1.68|1.22
    radius 5 mm                        621  784    854 1202  0.063/0.059        30  1.61|1.17
    1 grip vertex                      593  668    841 1133  0.068/0.043        30  1.69|1.19
    E*t / 10                           574  654    888 1165  0.538/0.348        47  1.74|1.13
    elastic2d stretch only             369  467    627  914  0.063/0.035        37  2.71|1.59
    13x11 grid                         992 1231   1271 1846  0.077/0.139        18  1.01|0.79
    elastic damping 1e-3               639  773    876 1165  0.062/0.198        32  1.56|1.14

The flex's own cost dominates: MuJoCo 4.0.1 rebuilds the sparse stiffness matrix of the
discrete integrator's metric (structure and values, bending and stretch stencils) every
step; the bending stencils alone cost about 250 us (`elastic2d stretch only`). Contacts with
the mold add 230-300 us (collision and constraint rows).
"""

from __future__ import annotations

import os

# numpy's OpenBLAS threads spin on the second core and slow MuJoCo down by a few percent.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from comanip.robot.fr3 import model_path  # noqa: E402
from comanip.sim.workcell.config import WorkcellConfig  # noqa: E402
from comanip.sim.workcell.geometry import mold_surface_z  # noqa: E402
from comanip.sim.workcell.loader import load_workcell_config  # noqa: E402
from comanip.sim.workcell.names import GRIPPER_JOINTS, PICK_SITE  # noqa: E402
from comanip.sim.workcell.runtime import Workcell  # noqa: E402

FR3_XML = model_path()
# Joint PD gains of Franka's joint impedance example; gravity is compensated by gravcomp.
KP = np.array([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0])
KD = np.array([50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0])


Modifier = Callable[[WorkcellConfig], WorkcellConfig]


def _set(**kw: object) -> Modifier:
    """A config modifier: keys are `section__field` (e.g. physics__tolerance=1e-4)."""
    def apply(c: WorkcellConfig) -> WorkcellConfig:
        for key, value in kw.items():
            section, name = key.split("__")
            c = dataclasses.replace(
                c, **{section: dataclasses.replace(getattr(c, section), **{name: value})})
        return c
    return apply


# Where the search started (the brief's settings: CG, tolerance 1e-6, native GJK/EPA, a box
# table), then one change at a time against the YAML defaults that were chosen from it.
BRIEF = dict(physics__tolerance=1e-6, physics__native_ccd=True, table__collision="box")
SETTINGS: dict[str, Modifier] = {
    "brief: CG tol 1e-6": _set(**BRIEF),
    "brief + Newton": _set(**BRIEF, physics__solver="Newton"),
    "brief + plane table": _set(**{**BRIEF, "table__collision": "plane"}),
    "brief + libccd": _set(**{**BRIEF, "physics__native_ccd": False}),
    "plane+libccd tol 1e-6": _set(physics__tolerance=1e-6),
    "plane+libccd tol 1e-5": _set(physics__tolerance=1e-5),
    "YAML defaults": _set(),
    "tol 1e-3": _set(physics__tolerance=1e-3),
    "elliptic cone": _set(physics__cone="elliptic"),
    "radius 1 mm": _set(ply__radius=0.001),
    "radius 5 mm": _set(ply__radius=0.005),
    "1 grip vertex": _set(ply__grip_vertices=1),
    "E*t / 10": _set(ply__young=2e7),
    "elastic2d stretch only": _set(ply__elastic2d="stretch"),
    "13x11 grid": _set(ply__count=(13, 11)),
    "elastic damping 1e-3": _set(ply__elastic_damping=1e-3),
    "elastic damping 1e-2": _set(ply__elastic_damping=1e-2),
}


class _JointPD:
    """A joint PD towards `target` (the controller in the loop); gravity is in gravcomp."""

    def __init__(self, model: mujoco.MjModel):
        """Resolve the arm's qpos, dof and actuator addresses."""
        names = range(1, 8)
        self.qadr = np.array([model.joint(f"fr3_joint{i}").qposadr[0] for i in names])
        self.vadr = np.array([model.joint(f"fr3_joint{i}").dofadr[0] for i in names])
        self.act = np.array([model.actuator(f"fr3_torque{i}").id for i in names])
        self.target = np.zeros(7)

    def __call__(self, d: mujoco.MjData) -> None:
        """Write the torques into d.ctrl."""
        d.ctrl[self.act] = KP * (self.target - d.qpos[self.qadr]) - KD * d.qvel[self.vadr]


def _ik_tcp(robot: mujoco.MjModel, q0: np.ndarray, tcp_goal: np.ndarray) -> np.ndarray:
    """Joint angles putting the TCP at tcp_goal with the start orientation (damped LS)."""
    d = mujoco.MjData(robot)
    d.qpos[:7] = q0
    mujoco.mj_kinematics(robot, d)
    site = robot.site("tcp").id
    r0 = d.site_xmat[site].reshape(3, 3).copy()
    jp, jr = np.zeros((3, robot.nv)), np.zeros((3, robot.nv))
    for _ in range(200):
        mujoco.mj_kinematics(robot, d)
        mujoco.mj_comPos(robot, d)
        e_p = tcp_goal - d.site_xpos[site]
        r_err = r0 @ d.site_xmat[site].reshape(3, 3).T
        e_r = 0.5 * np.array([r_err[2, 1] - r_err[1, 2], r_err[0, 2] - r_err[2, 0],
                              r_err[1, 0] - r_err[0, 1]])
        if np.linalg.norm(e_p) < 1e-7 and np.linalg.norm(e_r) < 1e-7:
            break
        mujoco.mj_jacSite(robot, d, jp, jr, site)
        j = np.vstack([jp, jr])[:, :7]
        d.qpos[:7] += j.T @ np.linalg.solve(j @ j.T + 1e-6 * np.eye(6), np.r_[e_p, e_r])
    return d.qpos[:7].copy()


def _smooth(i: int, n: int) -> float:
    s = min(1.0, i / n)
    return 3 * s * s - 2 * s**3


class Scenario:
    """One workcell (placeholder or FR3) with the phase drivers the benchmark times."""

    def __init__(self, cfg: WorkcellConfig, fr3: bool):
        """Build the cell; with `fr3`, the arm follows a joint PD through mj_step1/2."""
        robot = mujoco.MjSpec.from_file(str(FR3_XML)) if fr3 else None
        self.cell = Workcell.build(cfg, robot)
        self.cfg, self.fr3 = cfg, fr3
        self.pd = _JointPD(self.cell.model) if fr3 else None
        self.robot_model = mujoco.MjModel.from_xml_path(str(FR3_XML)) if fr3 else None
        self.q_pick = np.array(cfg.close_to_pick)
        if self.pd is not None:
            self.pd.target[:] = self.q_pick

    def step(self) -> float:
        """One physics step (controller between mj_step1 and mj_step2); seconds it took."""
        m, d = self.cell.model, self.cell.data
        t0 = time.perf_counter()
        if self.pd is None:
            mujoco.mj_step(m, d)
        else:
            mujoco.mj_step1(m, d)
            self.pd(d)
            mujoco.mj_step2(m, d)
        return time.perf_counter() - t0

    def _gripper_to(self, tcp: np.ndarray) -> np.ndarray:
        """Arm joints (FR3) or slide offsets (placeholder) putting the TCP at `tcp`."""
        pick = np.array(self.cell.data.site(PICK_SITE).xpos)
        if self.robot_model is None:
            return tcp - pick
        return _ik_tcp(self.robot_model, self.q_pick, tcp)

    def _command(self, target: np.ndarray) -> None:
        if self.pd is not None:
            self.pd.target[:] = target
        else:
            self.cell.data.ctrl[:3] = target

    def carry(self, steps: int) -> np.ndarray:
        """Lift gripper and hands 0.3 m in 0.5 s, then hold; per-step times [s]."""
        cell = self.cell
        pick = np.array(cell.data.site(PICK_SITE).xpos)
        start = self.q_pick if self.fr3 else np.zeros(3)
        end = self._gripper_to(pick + [0.0, 0.0, 0.3])
        h0 = cell.hand_positions()
        times = np.empty(steps)
        for i in range(steps):
            s = _smooth(i, 500)
            cell.set_hand_positions(h0[0] + [0, 0, 0.3 * s], h0[1] + [0, 0, 0.3 * s])
            self._command(start + s * (end - start))
            times[i] = self.step()
        return times

    def move_to_goal(self) -> None:
        """Teleport gripper, ply and hands 1 cm above the placement point, held flat."""
        cell, m, d = self.cell, self.cell.model, self.cell.data
        cell.reset()
        pick = d.site(PICK_SITE).xpos.copy()
        shift = np.array(self.cfg.goal_position) - pick + [0.0, 0.0, 0.01]
        target = self._gripper_to(pick + shift)
        if self.fr3:
            for i, name in enumerate(self.cfg.arm_joints):
                d.qpos[m.joint(name).qposadr[0]] = target[i]
        else:
            for i, name in enumerate(GRIPPER_JOINTS):
                d.qpos[m.joint(name).qposadr[0]] = target[i]
        self._command(target)
        cell.shift_ply(shift)
        h = cell.hand_positions() + shift
        cell.set_hand_positions(h[0], h[1])
        mujoco.mj_forward(m, d)

    def drape(self, steps: int) -> np.ndarray:
        """At the goal, the hands come 0.15 m closer and 0.14 m down in 0.5 s; step times [s]."""
        self.move_to_goal()
        cell = self.cell
        h0 = cell.hand_positions()
        times = np.empty(steps)
        for i in range(steps):
            off = np.array([-0.15, 0.0, -0.14]) * _smooth(i, 500)
            cell.set_hand_positions(h0[0] + off, h0[1] + off)
            times[i] = self.step()
        return times


def run(name: str, fr3: bool, steps: int) -> dict[str, float]:
    """Time both phases for one setting; returns the row of the table."""
    cfg = SETTINGS[name](load_workcell_config())
    sc = Scenario(cfg, fr3)
    carry = sc.carry(steps) * 1e6
    strain_carry = sc.cell.max_strain()
    drape = sc.drape(steps) * 1e6
    # Contact jitter: the fastest ply vertex over the mold [m/s] at the end of the drape (the
    # flaps hanging over the mold's sides still swing: undamped pendulums, left out).
    flex = sc.cell.flex_id
    m, d = sc.cell.model, sc.cell.data
    bodies = m.flex_vertbodyid[m.flex_vertadr[flex]:m.flex_vertadr[flex] + m.flex_vertnum[flex]]
    dofs = np.concatenate([np.arange(m.body_dofadr[b], m.body_dofadr[b] + 3) for b in bodies])
    x = sc.cell.ply_vertices()
    on_mold = ~np.isnan(mold_surface_z(cfg.mold, x[:, 0], x[:, 1]))
    speed = np.linalg.norm(d.qvel[dofs].reshape(-1, 3), axis=1)
    rest_speed = float(speed[on_mold].max()) if on_mold.any() else float("nan")
    # the first 200 steps of each phase are transients (warm start, contacts appearing)
    c, dr = carry[200:], drape[200:]
    return {
        "carry_med": float(np.median(c)), "carry_p95": float(np.percentile(c, 95)),
        "drape_med": float(np.median(dr)), "drape_p95": float(np.percentile(dr, 95)),
        "strain_carry": strain_carry, "strain_drape": sc.cell.max_strain(),
        "mold_contacts": sc.cell.ply_mold_contacts(), "rest_speed": rest_speed,
        "warnings": int(d.warning.number.sum()),
    }


class _TrialProbe:
    """A trial tap: the trial's simulated seconds per second of wall and of CPU time, from
    the end of the warm-up to the end (the CPU figure is what one core gives, however busy
    the machine is; wall time is inflated by other jobs), and the drape at the end: how high
    the ply's vertices over the mold lie above its surface."""

    def attach(self, loop: Any, node: Any, cell: Workcell) -> None:
        self.loop, self.cell = loop, cell
        self.sim0, self.wall0, self.cpu0 = loop.time, time.perf_counter(), time.process_time()

    def close(self, result: Any) -> None:
        sim = self.loop.time - self.sim0
        self.wall_rtf = sim / (time.perf_counter() - self.wall0)
        self.cpu_rtf = sim / (time.process_time() - self.cpu0)
        x = self.cell.ply_vertices()
        surface = mold_surface_z(self.cell.cfg.mold, x[:, 0], x[:, 1])
        over = ~np.isnan(surface)
        gap = (x[over, 2] - surface[over]) * 1e3
        self.on_mold = int(over.sum())
        self.gap_median_mm = float(np.median(gap)) if over.any() else float("nan")
        self.gap_max_mm = float(gap.max()) if over.any() else float("nan")


def run_trials(methods: list[str], scenes: list[str]) -> None:
    """Each method and scene at seed 0, one world and the co-simulation in turn: real-time
    factors of the stepping, and the two models' time, path, strain and drape side by
    side."""
    from comanip.experiments.operator.config import load_operator_config
    from comanip.experiments.trial import run_trial

    # The same person in both: hands re-aimed at the 2 ms ply's rate (the packaged 500 Hz).
    person = load_operator_config(hand_rate_hz=500.0)

    default = load_workcell_config().physics.ply_timestep
    models = {f"{name}{' (default)' if ply == default else ''}": ply
              for name, ply in (("one world (1 ms)", 0.001), ("co-sim (2 ms ply)", 0.002))}
    print(f"MuJoCo {mujoco.__version__}; per trial (seed 0): simulated seconds per CPU second "
          "(one core) and per wall second of stepping after the warm-up; time and path")
    head = (f"{'method':11s} {'scene':12s} {'model':22s} {'RT cpu':>6s} {'RT wall':>7s} "
            f"{'time s':>7s} {'path m':>6s} {'strain %':>8s} {'on mold':>7s} "
            f"{'gap med|max mm':>14s}")
    print(head)
    print("-" * len(head))
    for scene in scenes:
        for method in methods:
            for name, ply in models.items():
                probe = _TrialProbe()
                cfg = load_workcell_config(scene=scene, ply_timestep=ply)
                r = run_trial(method, scene, 0, operator_config=person, workcell_config=cfg,
                              taps=[probe])
                m = r.metrics
                print(f"{method:11s} {scene:12s} {name:22s} {probe.cpu_rtf:6.2f} "
                      f"{probe.wall_rtf:7.2f} {m.time_s:7.2f} {m.path_m:6.3f} "
                      f"{100 * m.peak_ply_strain:8.3f} {probe.on_mold:7d} "
                      f"{probe.gap_median_mm:6.1f}|{probe.gap_max_mm:6.1f}", flush=True)


def main() -> None:
    """Print the table: setting, us/step (median, p95) per phase, strain, real-time factor."""
    # MuJoCo 4.0.1 calls a stretch-only flex "without passive forces" at compile; it is not.
    warnings.filterwarnings("ignore", message="flex 'ply' is not rigid")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1000 steps per phase, not 3000")
    ap.add_argument("--only", nargs="*", default=None, help="setting names to run")
    ap.add_argument("--no-fr3", action="store_true", help="placeholder gripper only")
    ap.add_argument("--trials", nargs="*", metavar="METHOD", default=None,
                    help="whole trials instead (all methods when none is named): one world "
                         "against the co-simulation, side by side")
    ap.add_argument("--scenes", nargs="+", default=["no_obstacle", "obstacle"])
    args = ap.parse_args()
    if args.trials is not None:
        from comanip.experiments.metrics import METHODS

        run_trials(args.trials or list(METHODS), args.scenes)
        return
    steps = 1000 if args.quick else 3000
    names = args.only or list(SETTINGS)
    robots = [False] + ([True] if FR3_XML.exists() and not args.no_fr3 else [])
    print(f"MuJoCo {mujoco.__version__}, {steps} steps per phase at 1 ms; us per physics step "
          "(median, p95); strain = max |edge strain| after carry / drape; v_rest = fastest "
          "vertex over the mold at the end [mm/s]; RT = 1 ms / median step")
    head = (f"{'robot':11s} {'setting':24s} {'carry':>6s} {'p95':>5s} {'drape':>6s} {'p95':>5s} "
            f"{'strain c/d %':>12s} {'mold con':>8s} {'v_rest':>6s} {'RT c|d':>9s} warn")
    print(head)
    print("-" * len(head))
    for fr3 in robots:
        for name in names:
            r = run(name, fr3, steps)
            print(f"{'FR3+PD' if fr3 else 'placeholder':11s} {name:24s} {r['carry_med']:6.0f} "
                  f"{r['carry_p95']:5.0f} {r['drape_med']:6.0f} {r['drape_p95']:5.0f} "
                  f"{100 * r['strain_carry']:5.3f}/{100 * r['strain_drape']:.3f} "
                  f"{r['mold_contacts']:8d} {1000 * r['rest_speed']:6.1f} "
                  f"{1000 / r['carry_med']:4.2f}|{1000 / r['drape_med']:4.2f} {r['warnings']:4d}",
                  flush=True)


if __name__ == "__main__":
    main()
