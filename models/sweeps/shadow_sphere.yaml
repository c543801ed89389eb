# Where should the Shadow hand's first finger, ring finger and thumb touch the ball of shadow_sphere.yaml
# to lift it (+z in the palm frame of the MJCF world) fastest? A 3 x 3 patch of +-8 deg around each base
# contact: 729 contact sets. The wrist joints move every finger, so all five contacts form one group and
# every contact set is its own IK solve over the whole hand (the sweep for which `--workers N` pays most).
# Angles are seen from the ball's centre in the object frame (= world axes here).
name: shadow_sphere
base: ../grasps/shadow_sphere.yaml       # hand, object, contact links; its joints start every IK
metric: velocity
task_direction: [0.0, 0.0, 1.0]
top_k: 5
seed: 0
ik_restarts: 0
regions:
  rh_ffdistal: {azimuth_deg: [-107.0, -91.0], elevation_deg: [-56.6, -40.6], grid: [3, 3]}
  rh_rfdistal: {azimuth_deg: [79.8, 95.8], elevation_deg: [-66.6, -50.6], grid: [3, 3]}
  rh_thdistal: {azimuth_deg: [-168.5, -152.5], elevation_deg: [-25.5, -9.5], grid: [3, 3]}
