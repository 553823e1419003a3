# The simulated operator: one person who carries the ply's far edge and steers the robot.
# Every number has its source or reasoning beside it. These are NOT tuned to the paper's
# Table I: they describe a careful person handling an expensive, delicate prepreg sheet.
# Units SI. Each value lives here only: experiments/operator/config.py declares the keys
# and their allowed ranges. The four that set the methods' pace (decision_s,
# wrist_speed_mps, pull_speed_mps, reposition_s) are fitted to the paper's no-obstacle
# cells by `comanip calibrate`, within the human ranges and sources of calibration.yaml;
# their values live in operator_fitted.yaml, which the command writes. Loaded by comanip.experiments.operator.config's
# load_operator_config; override any key with `comanip trial|experiment --config FILE`
# (section `operator:`).

# --- arm movements ---------------------------------------------------------------------
# Mean hand speed of a planned transport movement while carrying a large sheet with a
# partner. Unconstrained reaching peaks at 1-1.5 m/s (mean ~0.5 m/s); dyadic transport of
# bulky objects is markedly slower (mean 0.2-0.3 m/s over ~1 m, e.g. Reed & Peshkin 2008,
# Mielke et al. 2017). A delicate ply, and a robot on the other end, make people careful:
# take the lower end.
hand_speed_mps: 0.2
# No hand moves faster than this while holding the sheet [m/s] (brisk reaching peaks at
# 1-1.5 m/s); it also keeps any re-aim from jerking the ply.
hand_max_speed_mps: 1.0
# How often the simulated hands are re-aimed [Hz], at most: never faster than the ply's
# world steps. A person's arm moves below 10 Hz, so any rate far above that gives the same
# person (tests/experiments/test_operator.py runs a trial at 1000 and at 500 Hz); 500 Hz is
# the 2 ms co-simulation's ply rate, so one world and the co-simulation run the same person.
hand_rate_hz: 500.0
# Shortest deliberate corrective movement [s] (Fitts-type corrections of a few cm last
# 0.4-0.8 s for a person moving a load).
min_movement_s: 0.6
# Visual reaction and choice time [s]: ~0.25 s simple reaction, 0.4-0.6 s when a decision
# about direction is involved (Hick-Hyman).
reaction_s: 0.5
# A person judges where the ply edge is relative to the mold mark by eye to about a
# centimetre at arm's length; errors smaller than this are not corrected.
correction_deadband_m: 0.012
# 1-sigma error of that visual judgement per look [m].
perception_noise_m: 0.004

# --- carrying the ply -----------------------------------------------------------------
# The ply's size and the person's arm springs come from config/workcell.yaml (ply, hands).
# When not pulling, a person keeps a carried sheet almost taut, to control it and keep its
# sag small: 2 cm below taut over 0.9 m is a sag of about 8 cm in the middle. (The paper's
# wrist offset, 0.85 m for the 0.9 m ply, is the robot's side of the same idea.)
carry_slack_m: 0.02
# Pulling the robot (compliance): the ply must be taut; the person leans into it with a
# gentle pull, enough to overcome the robot's joint friction (a few newtons at the TCP).
pull_force_n: 8.0
# Largest pull a careful person puts on an uncured prepreg sheet [N]: the paper worries
# that pulling damages the material; above this the person eases off.
max_pull_n: 15.0
# Placing by hand, the person pushes the robot's gripper (not the ply) [N]: people
# hand-guide cobots with 10-30 N (ISO/TS 15066 allows 140 N quasi-static on the hand).
max_push_n: 20.0
# ... and pushes harder while the edge does not come: effort grows by this much per metre
# of remaining error and second [N/(m s)] (1 N/s per mm).
push_build_up_n_per_m_s: 1000.0
# When correcting, a person aims the edge beyond the mark to make up for what the robot
# lacks, but never more than this far off the mark [m].
max_aim_offset_m: 0.06
# Pulling a compliant robot, the person aims the hands ahead of the planned edge position
# by this multiple of how far the edge lags behind it (proportional visual feedback; a
# gain of 1 at a 0.5 s delay is a stable, unhurried correction).
steering_gain: 1.0
# A corrective movement aims past the mark by half the error again: when a movement fell
# short (the robot's friction), people over-aim the next one (and stop when it is there).
correction_gain: 1.5
# Within this distance of the mark the person takes the ply's edge by the gripper and
# places it by hand (the paper: "by pulling or moving the ply while the robot follows").
guide_radius_m: 0.15
# Compliance and hybrid: to place the edge by hand the person, who holds the far corners
# 0.9 m away, lets them rest and moves round to the gripper (`reposition_s`, fitted).
# How the person's hands follow a ply that the robot leads (voice, predefined): a
# first-order lag of this time constant [s] (visuomotor tracking of a slowly moving
# target, 0.2-0.4 s).
follow_time_constant_s: 0.3
# Hands lift the far edge this much above the gripper while carrying [m], so the sheet
# does not drag on the table.
carry_lift_m: 0.03
# ... and at least this high above the table [m]: the mold's crown is at 0.20 m and the
# sheet sags ~8 cm between the gripper and the hands, so the person carries the far edge
# at about 0.35 m to clear it (then lays it down) rather than dragging it across.
carry_min_height_m: 0.35
# The person lifts the gripped edge to this height before carrying it across and lowers
# it onto the mold at the end [m]: the mold's crown is 0.20 m and the sheet sags below the
# edge. (The paper's predefined via point is at 0.27 m for the same reason.)
carry_height_m: 0.3

# --- obstacle ----------------------------------------------------------------------------
# Clearance a person keeps between the hanging ply and the bar [m]: the sheet sags ~5-10 cm
# between gripper and hands, so the edge goes well above the bar.
obstacle_clearance_m: 0.12

# --- speech ------------------------------------------------------------------------------
# Speaking rate for short imperative commands: conversational English is 2.5-3 words/s
# (150-180 wpm); commands to a machine are said slower and clearer.
speech_words_per_s: 2.2
# From the end of speech to the recognised command (end-of-utterance silence plus decoding
# in the paper's edge SDK; pocketsphinx measured here: ~0.3 s endpoint + 21 ms).
recognition_delay_s: 0.35
# Voice: after a step finishes, the person looks, judges the remaining error and chooses
# the next command (`decision_s`, fitted).
# The paper's stepwise voice method: 10 cm steps; the last step of an axis is said as the
# remaining distance in whole centimetres.
voice_step_m: 0.1

# --- wrist tracking ---------------------------------------------------------------------
# What the camera pipeline reports of the right wrist: a RealSense D435 at 30 Hz, about
# 50-70 ms from exposure to the published pose (the paper's YOLO pipeline). Noise: the
# D435's depth RMS error is about 1-2 % of the distance (Intel's datasheet: < 2 % at 2 m),
# 1.5-3 cm at the operator's 1.5 m, and the keypoint itself jitters by a few pixels (5-10 mm
# at that range): 1 cm per axis is on the kind side. These are the raw detections: as in the
# perception node, the tracker's Kalman filter (perception/vision/tracker.py, its default
# process noise) smooths them before they are published, to about 6 mm RMS per axis.
camera_rate_hz: 30.0
camera_latency_s: 0.06
camera_noise_m: 0.01
# Wrist tracking couples the person to the robot by sight only: no pull tells them that the
# robot lags or that the sheet is tightening, so they move while watching the gripper
# (`wrist_speed_mps`, fitted). Pulling a zero-stiffness robot through the sheet
# (compliance), the person keeps it taut but unstressed (`pull_speed_mps`, fitted).
# Hybrid: the person switches from wrist tracking to voice when the ply is this close [m].
hybrid_near_m: 0.08
