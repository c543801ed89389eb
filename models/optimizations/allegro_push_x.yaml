# Problem 2 on a real hand: example-robot-data's right Allegro hand pushes the 35 mm ball of allegro_sphere.yaml
# along +x (out of the palm), maximising M_v(+x) [m^2]. The base is allegro_sphere.yaml's grasp without its
# contact offsets and joints: each contact touches with its 12 mm fingertip sphere, rolling over it (the
# contact is the sphere's point closest to the ball, held on the ball by their signed distance d = 0; IK
# places the base with each tip sphere tangent at its contact), and every other shape of the hand's collision
# geometry stays out of the ball and apart between fingers (one collision model, coal); force closure with
# mu = 0.5. Each contact stays in a patch around its base contact (seen from the ball's centre, object frame =
# world axes): the fingertips cannot reach most of the ball, and the patches keep the coarse IK cheap.
name: allegro_push_x
base:                                    # allegro_sphere.yaml without offsets; its ik_start starts every IK
  name: allegro_sphere
  hand: allegro_right
  object:
    shape: sphere
    radius: 0.035
    position: [0.060, 0.0, 0.060]
    orientation_rpy: [0.0, 0.0, 0.0]
  contacts:                                # points on the object, object frame [m]
    - {name: index, link: link_3.0_tip, point: [0.0, 0.034866814433, 0.003050450996]}
    - {name: middle, link: link_7.0_tip, point: [-0.020075175272, 0.0, 0.02867032155]}
    - {name: ring, link: link_11.0_tip, point: [-0.010849143173, -0.029807775887, 0.014791639161]}
    - {name: thumb, link: link_15.0_tip, point: [0.004297573139, 0.004297573139, -0.034468271355]}
  ik_start:                                 # where IK starts when a comparison or sweep moves the contacts
    index: [0.0, 0.1, 1.1, 1.1]
    middle: [0.0, -0.1, 0.5, 1.6]
    ring: [0.3, -0.1, 0.9, 1.3]
    thumb: [1.396, 0.3, 1.2, 0.3]
  model: paper
  reference_point: com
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
  link_radius: 0.009                     # the centre-line fallback (unused: the hand has collision geometry)
seed: 0
starts: 8
samples_per_contact: 12
manifold_samples: 24
recombinations: 3
cone_edges: 8
