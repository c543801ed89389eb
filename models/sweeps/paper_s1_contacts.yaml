# Where should the built-in hand touch the 20 mm sphere to move it upwards fastest? Each of the S1
# contacts may move +-20 deg in azimuth around its S1 azimuth and from 30 deg below to 30 deg above the
# equator: a 5 x 7 grid per contact, 42875 contact sets, 105 IK solves (one per finger and point).
# Angles are seen from the sphere's centre in the object frame (= world axes here).
name: paper_s1_contacts
base: ../grasps/paper_s1.yaml            # hand, object, contact links; S1's joints start every IK
metric: velocity
task_direction: [0.0, 0.0, 1.0]
top_k: 5
seed: 0
regions:
  c1: {azimuth_deg: [160.0, 200.0], elevation_deg: [-30.0, 30.0], grid: [5, 7]}
  c2: {azimuth_deg: [280.0, 320.0], elevation_deg: [-30.0, 30.0], grid: [5, 7]}
  c3: {azimuth_deg: [40.0, 80.0], elevation_deg: [-30.0, 30.0], grid: [5, 7]}
