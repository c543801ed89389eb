# Problem 2 on the Shadow hand (MuJoCo Menagerie MJCF, 24 joints with the wrist): the first finger, the
# middle finger and the thumb of shadow_sphere.yaml push its 28 mm ball along +x (the same task direction as
# allegro_push_x.yaml), maximising M_v(+x) [m^2]. The base is shadow_sphere.yaml's posture with three of its
# five contacts (the ring and little fingers keep their joints, free to move, and must stay out of the ball
# like every other shape). Each contact touches with its distal link's real shape (the MJCF's convex mesh),
# rolling over it: the contact is the shape's point closest to the ball (coal), held on the ball by their
# signed distance d = 0; force closure with mu = 0.5. The wrist moves every finger, so the three contacts are
# one group: the coarse sweep solves IK for every triple of samples (6 per contact, 216 triples). MuJoCo's
# mj_geomDistance checks the best grasp in tests/test_contact_truth.py.
name: shadow_push_x
base:                                    # shadow_sphere.yaml with three contacts (explicit joints)
  name: shadow_sphere
  hand: ../hands/shadow_hand/right_hand.xml
  object:
    shape: sphere
    position: [0.39023905523773217, -0.0017192781981929528, 0.0555939799505033]
    radius: 0.02772389672673127
  contacts:
  - name: rh_ffdistal
    link: rh_ffdistal
    point: [0.0015070749575119737, -0.01923171982417947, -0.019911909184986847]
  - name: rh_mfdistal
    link: rh_mfdistal
    point: [0.0011111029458837922, -0.0007680706149691164, -0.02769097267140557]
  - name: rh_thdistal
    link: rh_thdistal
    point: [-0.025076729011742648, -0.011473169432348012, -0.002852804753697787]
  joints:
    rh_ffdistal: [-0.0688051853027435, -0.5353231791239955, -0.3292200065661534, 1.1342589524840099,
      0.32376887411728283, 0.32376887411728283]
    rh_mfdistal: [-0.0688051853027435, -0.5353231791239955, -0.14217665979289668, 0.9040090395710569,
      0.5667061948634247, 0.5667061948634247]
    rh_rfdistal: [-0.0688051853027435, -0.5353231791239955, 0.20297488684092405, 1.1932864205039402,
      0.15434049183457527, 0.15434049183457527]
    rh_lfdistal: [-0.0688051853027435, -0.5353231791239955, 0.3040928426377149, -0.34593686452240135,
      1.006505455012729, 0.47640863691205204, 0.47640863691205204]
    rh_thdistal: [-0.0688051853027435, -0.5353231791239955, 0.11989815029459093, 1.193964059538053,
      0.164247355501039, 0.43131722619167556, 0.14814480733765564]
  model: paper
  reference_point: com
  surface_tolerance: 0.0001
  ik_tolerance: 1.0e-06
metric: velocity
task_direction: [1.0, 0.0, 0.0]
regions:                                 # patches around the base contacts (object frame = world axes)
  rh_ffdistal: {azimuth_deg: [-140.0, -40.0], elevation_deg: [-75.0, 0.0]}
  rh_mfdistal: {azimuth_deg: [-180.0, 180.0], elevation_deg: [-89.0, -45.0]}
  rh_thdistal: {azimuth_deg: [150.0, 250.0], elevation_deg: [-45.0, 30.0]}
constraints:
  stability: force_closure
  friction: 0.5
  min_quality: 0.0
  finger_collisions: true
  penetration_tolerance: 0.0
seed: 0
starts: 3
samples_per_contact: 6
manifold_samples: 8
recombinations: 0                        # one group (the wrist): nothing to recombine
cone_edges: 8
