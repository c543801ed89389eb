# Where should the Allegro hand's four fingertips touch the ball of allegro_sphere.yaml to push it along
# +x (out of the palm) fastest? 8 seeded random points per finger, uniform in solid angle on a patch
# around each base contact (mostly inside each finger's reach; some points are not): 4096 contact sets
# from 32 IK solves, since the fingers share no joints.
# Angles are seen from the ball's centre in the object frame (= world axes here).
name: allegro_sphere
base: ../grasps/allegro_sphere.yaml      # hand, object, contact links; its ik_start starts every IK
metric: velocity
task_direction: [1.0, 0.0, 0.0]
top_k: 5
seed: 7
ik_restarts: 2
penetration_tolerance: 4.0e-3            # the distal links' collision boxes are wider than the fingertips
regions:
  index: {azimuth_deg: [80.0, 120.0], elevation_deg: [-10.0, 40.0], samples: 8}
  middle: {azimuth_deg: [150.0, 210.0], elevation_deg: [45.0, 75.0], samples: 8}
  ring: {azimuth_deg: [240.0, 280.0], elevation_deg: [-5.0, 40.0], samples: 8}
  thumb: {azimuth_deg: [40.0, 120.0], elevation_deg: [-89.0, -60.0], samples: 8}
