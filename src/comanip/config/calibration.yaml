# What `comanip calibrate` fits: the operator parameters that set each method's pace, each
# within a human range from the literature, fitted to the paper's Table I times on the
# cells given (--cells no_obstacle); the other scene is then predicted without a refit.
# Loaded by comanip.experiments.calibrate; the fitted values go to operator_fitted.yaml.
#
# One parameter per method, fitted in this order on that method's trials, each given the
# values fitted before it (`acts_on`: every method whose pace the parameter sets):
# the value at which the method's mean trial time is the paper's, a root of their log
# ratio found by scipy.optimize.brentq between the range's ends (where the ends do not
# bracket the paper's time, the nearer end). Predefined has none: the robot sets its pace.
seed: 0          # the experiment's seed: the fit runs the experiment's own trials
reps: 2          # trials per evaluation (different seeds), run in parallel
xatol: 0.02      # the search stops within this fraction of the range
maxiter: 12      # iterations of the search per parameter at most (after its two ends)
parameters:
  # After a step ends, the person looks at the ply, judges the remaining error and chooses
  # the next voice command. Choosing one of N alternatives takes 0.2 + 0.15 log2(N + 1) s
  # (Hick 1952; Hyman 1953): 0.6-0.8 s for the 6 directions and a distance; naming a
  # chosen word takes a further 0.6-1.2 s from concept to articulation (Indefrey & Levelt
  # 2004). The upper end allows for waiting for the hanging sheet to stop swinging and a
  # second look at it, a judgement.
  decision_s:
    method: voice
    range: [0.6, 3.0]
    acts_on: [voice, hybrid]
  # The mean speed of the hand the robot follows by sight (wrist tracking). The upper end:
  # carrying a bulky object with a partner, people move at a mean 0.2-0.3 m/s (Reed &
  # Peshkin 2008; Mielke et al. 2017). The lower end is a judgement, not a source: without
  # a haptic coupling, watching a robot that lags at its 50 N/m following stiffness, a
  # person who is still learning the method (the paper: "learning to use this control
  # method effectively takes time") moves a few cm/s.
  wrist_speed_mps:
    method: wrist
    range: [0.03, 0.3]
    acts_on: [wrist, hybrid]
  # Hybrid and compliance: letting the far corners rest and moving round the mold to the
  # gripper, about a metre of careful side-steps (slow gait 0.3-0.6 m/s; Bohannon 1997's
  # comfortable gait is 1.3-1.4 m/s) and a reach to grasp the edge (0.6-1.0 s; Jeannerod
  # 1984).
  reposition_s:
    method: hybrid
    range: [1.5, 6.0]
    acts_on: [hybrid, compliance]
  # The mean speed at which the person walks the ply while pulling the zero-stiffness robot
  # through it (compliance). The upper end: the carrying speeds above (0.2-0.3 m/s). The
  # lower end is a judgement: pulling an uncured sheet that must not be strained, at a
  # slow, careful 5 cm/s.
  pull_speed_mps:
    method: compliance
    range: [0.05, 0.3]
    acts_on: [compliance]
