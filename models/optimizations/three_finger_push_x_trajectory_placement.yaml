# The +x push of three_finger_push_x_trajectory.yaml, with the workpiece's placement free as well: the whole
# path may move relative to the palm by t (world axes) and turn by rpy about the world axes through its first
# CoM (the direction of motion turns with it). x = 0 (the file's own placement) is the search's start and a
# placement is kept only when it ranks better, so the optimum is at least the fixed placement's. Measured
# (README): within these bounds no placement lets a grasp follow the whole 10 mm either (exit code 1).
name: three_finger_push_x_trajectory_placement
base: ../grasps/paper_s1.yaml
metric: velocity
trajectory:
  path:
    to: [0.010, 0.0, 0.05232050807568877]
    samples: 11
trajectory_objective: min
placement:
  translation: [[-0.004, 0.004], [-0.004, 0.004], [-0.004, 0.004]]   # [m] along the world x, y, z axes
  rotation_deg: [[0.0, 0.0], [0.0, 0.0], [-15.0, 15.0]]             # [deg] roll, pitch, yaw (world axes)
constraints:
  stability: force_closure
  friction: 0.5
  finger_collisions: true
  penetration_tolerance: 0.0
seed: 0
starts: 4
samples_per_contact: 96
manifold_samples: 128
cone_edges: 8
