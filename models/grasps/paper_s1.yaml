# The seed paper's symmetric grasp S1: three contacts on the sphere's equator.
# Units: metres and radians. World frame = the hand's palm frame (z up).
name: paper_s1
hand: three_finger
hand_args: {}
object:
  shape: sphere
  radius: 0.020
  # h = l1 + l2 sin30 + l3 sin120 above the palm (see paper-notes: built-in hand geometry)
  position: [0.0, 0.0, 0.05232050807568877]
  orientation_rpy: [0.0, 0.0, 0.0]
contacts:                                  # points on the object, object frame [m]
  - {name: c1, link: f1_tip, point: [-0.020, 0.0, 0.0]}
  - {name: c2, link: f2_tip, point: [0.010, -0.017320508075688773, 0.0]}
  - {name: c3, link: f3_tip, point: [0.010, 0.017320508075688773, 0.0]}
joints:                                    # the paper's S1 joint angles [rad]
  f1: [0.0, 0.5235987755982988, 1.5707963267948966]
  f2: [1.0471975511965976, 0.5235987755982988, 1.5707963267948966]
  f3: [2.0943951023931953, 0.5235987755982988, 1.5707963267948966]
model: paper
reference_point: com
