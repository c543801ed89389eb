# Problem 2 for a known object path: the built-in hand pushes the 20 mm sphere of paper_s1.yaml 10 mm along
# +x (world frame) in 11 waypoints, the contacts fixed on the ball and on the fingertips. The optimiser
# chooses the start grasp (posture and contacts at the first waypoint); each candidate is followed along the
# path (IK from waypoint to waypoint, as `dexmanip trajectory` follows it) and judged at every waypoint under
# the default constraints (contacts on the surface, joint limits, no collision geometry inside the ball or
# another finger, force closure with mu = 0.5). A candidate whose path fails at a waypoint is infeasible.
# The objective is min_k M_v(t_k) [m^2] along the path's tangent t_k = +x (trajectory_objective: mean averages),
# judged 4x refined between waypoints, a singularity of a finger's J_iCv crossed on the way being a failure.
# Measured (README): no start follows the whole 10 mm on this hand (every one collides or crosses a
# singularity; exit code 1); shorten `to` to 3 mm and S1 and the optimum (1.55x S1) follow it.
name: three_finger_push_x_trajectory
base: ../grasps/paper_s1.yaml
metric: velocity
trajectory:
  path:
    to: [0.010, 0.0, 0.05232050807568877]   # the CoM's final position [m] (world frame), from the base's
    samples: 11                              # waypoints, both ends included
  max_joint_step: 0.25                       # [rad] more between waypoints: a branch jump (a failure)
  refine: 4                                  # the judge follows 4 poses per segment
trajectory_objective: min
constraints:
  stability: force_closure
  friction: 0.5
  finger_collisions: true
  penetration_tolerance: 0.0
seed: 0
starts: 4
samples_per_contact: 96                      # denser than the single instant: few contacts follow the path
manifold_samples: 128
cone_edges: 8
