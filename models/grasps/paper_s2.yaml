# The seed paper's grasp S2: contacts above the equator. The paper prints C1 = (-r, 0, r/2), which lies
# 2.36 mm outside the sphere; following paper-notes, the S2 contacts are the sphere's points at height
# r/2 on the S1 azimuths, the finger bases stay where S1 put them, and inverse kinematics finds the joints.
# Units: metres and radians. World frame = the hand's palm frame (z up).
name: paper_s2
hand: three_finger
hand_args: {}
object:
  shape: sphere
  radius: 0.020
  position: [0.0, 0.0, 0.05232050807568877]
  orientation_rpy: [0.0, 0.0, 0.0]
contacts:                                  # (r cos30 on the S1 azimuths, r/2) in the object frame [m]
  - {name: c1, link: f1_tip, point: [-0.017320508075688773, 0.0, 0.010]}
  - {name: c2, link: f2_tip, point: [0.008660254037844387, -0.015, 0.010]}
  - {name: c3, link: f3_tip, point: [0.008660254037844387, 0.015, 0.010]}
ik_start:                                  # start IK from S1 so each finger keeps its S1 elbow
  f1: [0.0, 0.5235987755982988, 1.5707963267948966]
  f2: [1.0471975511965976, 0.5235987755982988, 1.5707963267948966]
  f3: [2.0943951023931953, 0.5235987755982988, 1.5707963267948966]
model: paper
reference_point: com
