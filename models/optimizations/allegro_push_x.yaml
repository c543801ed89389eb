# Problem 2 on a real hand: example-robot-data's right Allegro hand pushes the 35 mm ball of allegro_sphere.yaml
# along +x (out of the palm), maximising M_v(+x) [m^2]. Each contact is the point of its 12 mm fingertip sphere
# given by the base's offset (in the tip frame); the hand's collision geometry is kept out of the ball (the
# touching pads excused) and apart between fingers; force closure with mu = 0.5. (link_radius is the
# centre-line fallback for a hand without collision geometry.) Each contact stays in a patch around its base
# contact (seen from the ball's centre, object frame = world axes): the fingertips cannot reach most of the
# ball, and the patches keep the coarse IK cheap.
name: allegro_push_x
base: ../grasps/allegro_sphere.yaml      # its ik_start starts every coarse IK
metric: velocity
task_direction: [1.0, 0.0, 0.0]
regions:
  index: {azimuth_deg: [60.0, 130.0], elevation_deg: [-30.0, 50.0]}
  middle: {azimuth_deg: [140.0, 220.0], elevation_deg: [20.0, 85.0]}
  ring: {azimuth_deg: [230.0, 300.0], elevation_deg: [-30.0, 50.0]}
  thumb: {azimuth_deg: [-60.0, 150.0], elevation_deg: [-89.0, -40.0]}
constraints:
  stability: force_closure
  friction: 0.5
  min_quality: 0.0
  finger_collisions: true
  penetration_tolerance: 0.0
  link_radius: 0.009
seed: 0
starts: 8
samples_per_contact: 12
manifold_samples: 24
recombinations: 3
cone_edges: 8
