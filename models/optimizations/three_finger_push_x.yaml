# Problem 2 on the built-in hand: where should the three fingertips touch the 20 mm sphere of paper_s1.yaml,
# and in which posture, to push it along +x (world frame) fastest, M_v(+x) [m^2]? The default
# constraints: contacts on the surface, joint limits, the hand's collision geometry (links of 2.5 mm radius,
# joint balls, fingertip pads) neither inside the sphere nor overlapping between fingers (link_radius is the
# centre-line fallback for hands without collision geometry), and force closure (mu = 0.5, 8 cone edges,
# epsilon > 0). S1 gives 1.0576e-5 m^2. Without stability and finger collisions the optimum is each finger's
# own (about 4.12e-4 m^2, fingers crossing under the ball; see docs/paper-notes.md).
# Angles are seen from the sphere's centre in the object frame (= world axes here).
name: three_finger_push_x
base: ../grasps/paper_s1.yaml            # hand, object, contact links; S1's joints start one local solve
metric: velocity
task_direction: [1.0, 0.0, 0.0]
constraints:
  stability: force_closure
  friction: 0.5
  min_quality: 0.0
  finger_collisions: true
  penetration_tolerance: 0.0
  link_radius: 0.0025
seed: 0
starts: 12
samples_per_contact: 32                  # per contact, uniform in solid angle over the whole surface
manifold_samples: 48                     # per finger: random postures projected onto the surface
cone_edges: 8
