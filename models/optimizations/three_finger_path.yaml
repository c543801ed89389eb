# Problem 2 for a known object path: the built-in hand moves the sphere of paper_s1.yaml along +x, then
# diagonally up, then straight up (world frame). The posture must serve every direction of the path, so the
# objective is the bottleneck min_j M_v(p_j) [m^2] (objective: mean averages instead). Default constraints
# (force closure with mu = 0.5, fingers apart, no link centre line inside the sphere).
name: three_finger_path
base: ../grasps/paper_s1.yaml
metric: velocity
task_directions:
  - [1.0, 0.0, 0.0]
  - [0.7071067811865476, 0.0, 0.7071067811865476]
  - [0.0, 0.0, 1.0]
objective: min
seed: 0
starts: 12
samples_per_contact: 32
manifold_samples: 48
