# The paper's workcell (section V): table, curved aluminium mold, the ply, and for the second
# scene an aluminium profile bar on small blocks between the pick area and the mold.
# Units SI; positions in the robot base frame fr3_link0 (x forward, y left, z up); the table
# top is z = 0. Loaded by comanip.sim.workcell.loader.load_workcell_config; every key is checked.
# Each value lives here only: sim/workcell declares the keys, their types and allowed
# ranges, and the defaults of what is no reasoned value (the scene, which each trial picks,
# and the FR3 model's body, site and joint names). Override any key with
# `comanip trial|experiment|node --config FILE` (section `workcell:`).

table:
  # Reaches from behind the robot base (x = -0.3) past the far end of the ply at the goal
  # (x = 1.54) and from the pick area's right edge (y = -1.06) past the mold (y = 0.19).
  center_xy: [0.7, -0.35]
  size_xy: [2.0, 1.9]
  thickness: 0.05           # only the top slab is modelled
  friction: 0.6             # backing film on a laminated table top (judgement)
  # plane: the ply meets the table top as an infinite plane z = 0, one contact per vertex
  # (MuJoCo's cheapest flex collision): draped step 1268 -> 1133 us against box, whose
  # box-triangle test gives several contacts per element (benchmarks/workcell.py). The ply
  # stays over the table's outline in this workcell. box: a finite slab.
  collision: plane

mold:
  # A box whose top is a cylinder section curved along x (the ply's long direction), axis
  # along y. Footprint 0.6 x 0.5 m: the paper's "simplified aluminium mold" is smaller than
  # the 0.9 x 0.75 m ply, which overhangs it as in a real layup.
  # Placed so that the placement point (the paper's goal TCP) lies over the mold 3 cm inside
  # its near edge (x = 0.613) and on its centre line: x = 0.64293 - 0.03 + 0.3.
  center_xy: [0.913, -0.062]
  length: 0.6               # along x, the curved direction [m]
  width: 0.5                # along y, the cylinder axis [m]
  edge_height: 0.14         # top at the near and far edges [m]
  # Crown 6 cm above the edges (radius 0.78 m). With it the surface under the goal TCP
  # (z = 0.15659) is at 0.1516: 5 mm below the TCP, the ply's thickness plus contact margin.
  crown_height: 0.2
  segments: 24              # facets of the convex collision mesh; chord error < 0.1 mm
  friction: 0.8             # uncured prepreg is tacky on aluminium (judgement)

obstacle:
  # A 40x40 mm aluminium profile bar on two small blocks. It runs along x at y = -0.2, between
  # the pick footprint of the ply (y <= -0.312) and its goal footprint (x >= 0.643), so the
  # ply cannot reach the mold without being lifted over the bar. The straight line from the
  # pick TCP to the goal TCP crosses y = -0.2 at x = 0.54, z = 0.138: the bar (x 0.2..0.6,
  # z 0.118..0.158) is built around that point, so the straight path is blocked.
  center_xy: [0.4, -0.2]
  yaw: 0.0                  # rotation about z [rad]; 0 = bar along x
  length: 0.4               # [m]
  profile: 0.04             # 40 x 40 mm profile
  block_height: 0.118       # bar bottom [m]: puts the bar's centre on the pick-goal line
  block_size_xy: [0.05, 0.05]
  block_inset: 0.05         # from each bar end to its block [m]
  friction: 0.5             # anodised aluminium vs backing film (judgement)

ply:
  length: 0.9               # along x: gripper edge to operator edge [m] (paper: 0.9 x 0.75)
  width: 0.75               # along y: the short edge the gripper holds at its middle [m]
  # About 0.3 kg: 0.9 x 0.75 m = 0.675 m^2 at 0.44 kg/m^2 (a 300 g/m^2 fibre prepreg with
  # about 35 % resin plus its backing film).
  mass: 0.3
  count: [10, 9]            # vertices along x, y: the smallest grid asked for (9: a middle vertex)
  # Continuum elasticity: stretch scales with E*t (6e4 N/m), bending with E*t^3/12
  # (4.9e-4 N m): nearly inextensible (0.1 % strain hanging, 0.25 % pulled taut with 20 N)
  # yet soft in bending (gravity bending length (D/w)^(1/3) = 5 cm: it drapes). E/10 nears
  # the 1 % limit (0.78 %); real prepreg is stiffer in plane (E*t ~ 1e7 N/m), but 10x E costs
  # 1.2x per step (more CG iterations) for strain nobody measures.
  # both: stretch and bending elasticity. stretch: no bending stiffness, half the step cost
  # (MuJoCo 4.0.1 assembles the bending stencils into the metric every step; see
  # benchmarks/workcell.py), the sheet then folds freely along mesh edges.
  elastic2d: both
  young: 2.0e+8             # [Pa]
  poisson: 0.3
  thickness: 3.0e-4         # [m], ply plus backing film
  # Rayleigh damping of the elasticity [s]: 1e-3 and 1e-2 cost 5-20 % more per step and did
  # not settle the draped ply faster (MuJoCo refuses joint damping on flex vertices, so
  # there is no air drag: a hanging ply swings for seconds).
  elastic_damping: 0.0
  # Collision radius of the sheet [m]: the ply rests 2-5 mm above the mold. 1 and 5 mm were
  # 1.2x faster in the drape but with fewer mold contacts and 4x the strain there.
  radius: 0.002
  friction: 0.8             # tacky prepreg (judgement)
  condim: 3                 # sliding friction, no torsion: enough to stay on the curved mold
  grip_vertices: 3          # middle vertices of the short edge held by the gripper (0.19 m span)
  # Connect equalities of gripper and hands: stiff, critically damped (in a slower ply
  # world the time constant is raised to 5 of its steps, see physics.ply_timestep).
  grip_solref: [0.005, 1.0]

physics:
  timestep: 0.001           # the FR3's 1 kHz torque loop
  # The ply's world steps at this period, the arm, controller and gripper at `timestep` in a
  # world of their own, coupled through the grip's forces (sim/cosim.py); 0.001: one world.
  # A ply step costs the same at 1 and 2 ms (its stiffness matrix is rebuilt every step), so
  # 0.002 steps a trial at 1.5-1.9x real time instead of 1.1-1.5x, with the same forces
  # to 5 % (tests/sim/test_cosim.py). The holds' time constant is at least 5 ply steps
  # (sim/workcell/holds.py, HOLD_MIN_STEPS: 0.01 s at 2 ms), their solimp raised to keep
  # the same give at rest; at 0.005 s the sheet of a wrist trial buckled up under the
  # gripper. With that, every method x scene cell settles at 2 ms, most within 5 % of one
  # world's time and 3 % of its path, but not all (docs/performance.md): one world stays
  # the default.
  ply_timestep: 0.001
  # integrator is always "discrete" (elastic2d is refused by implicit/implicitfast); PGS and
  # noslip are refused with a discrete flex. Chosen from benchmarks/workcell.py.
  solver: CG                # Newton: 1.2-1.7x slower per step here (benchmarks/workcell.py)
  iterations: 100           # also caps the PCG of the M + h^2 K solve; never reached here
  ls_iterations: 50         # 5 was no faster
  # Also the PCG tolerance of the M + h^2 K solve. 1e-6 -> 1e-4: carry 609 -> 541 us, drape
  # 877 -> 788 us, same strain and rest gap. 1e-3 saves 2 % more, settles slower on the mold
  # and once showed 4.5 ms p95 spikes in the carry.
  tolerance: 1.0e-4
  cone: pyramidal           # elliptic: twice the mold contacts, 1.15x slower drape
  # false: libccd (MPR) instead of MuJoCo's native GJK/EPA for ply-vs-mold (mesh): fewer
  # contacts, same rest gap; draped step 1133 -> 877 us (benchmarks/workcell.py).
  native_ccd: false
  robot_environment_contacts: false  # the ply collides with table, mold, obstacle only

hands:
  # The person's hands hold the far corners on spring-damper "arms" below the aimed (mocap)
  # positions: a pull on the ply moves a hand as it moves a person's hand.
  stiffness: 400.0          # [N/m] human arm endpoint stiffness 300-900 N/m (Mussa-Ivaldi et al. 1985)
  damping: 20.0             # [N s/m] about 0.7 of critical for the moving mass
  mass: 0.5                 # [kg] hand plus the part of the forearm that moves with the corner

# The paper's "close to pick" joints [rad]: the ply starts flat with its short-edge middle
# vertex at the TCP of this pose.
close_to_pick: [-1.02672, 0.83166, -0.34892, -1.56796, 0.35808, 2.39175, -2.33073]
# TCP of close_to_pick (modified DH of fr3_parameters.json, flange 0.107, TCP 0.1034 beyond):
# the grip point when no robot model is attached.
pick_position: [0.17429, -0.68722, 0.07320]
# The paper's APPROACH trajectory: via point and goal (placement), quaternions [x, y, z, w].
via_position: [0.22620, -0.37674, 0.27234]
via_quat_xyzw: [0.75748, 0.65257, -0.00071, -0.01937]
goal_position: [0.64293, -0.06159, 0.15659]
goal_quat_xyzw: [0.708063, 0.705085, 0.027606, -0.027178]
