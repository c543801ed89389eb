# The base sweep of the built-in hand's design studies (models/studies/three_finger_links*.yaml): where
# may the three fingertips touch the 20 mm sphere of S1? Each contact may move +-20 deg in azimuth around
# its S1 azimuth and 30 deg below to 30 deg above the equator, a 5 x 5 grid per contact: 15625 contact
# sets from 75 IK solves (each with the fingers' collision check), 0.1 to 0.5 s per design. A study sets
# the task direction and the hand's link lengths per design; the S1 joints start every IK.
# Angles are seen from the sphere's centre in the object frame (= world axes here).
name: three_finger_design_base
base: ../grasps/paper_s1.yaml
metric: velocity
task_direction: [1.0, 0.0, 0.0]
top_k: 1
seed: 0
ik_restarts: 0                  # IK from the S1 joints only (restarts cost time, not better designs here)
regions:
  c1: {azimuth_deg: [160.0, 200.0], elevation_deg: [-30.0, 30.0], grid: [5, 5]}
  c2: {azimuth_deg: [280.0, 320.0], elevation_deg: [-30.0, 30.0], grid: [5, 5]}
  c3: {azimuth_deg: [40.0, 80.0], elevation_deg: [-30.0, 30.0], grid: [5, 5]}
