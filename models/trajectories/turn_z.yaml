# The paper's S1 grasp turns the ball about the vertical axis through its centre by 0.3 rad (17.2 deg), the
# contacts fixed on the ball and on the fingertips, in 11 waypoints. For a pure rotation the tangent is the
# rotation axis and the metric the angular one, M_w about that axis.
# Units: metres and radians. World frame = the hand's palm frame (z up).
name: turn_z
base: ../grasps/paper_s1.yaml
metric: angular
path:
  to_rpy: [0.0, 0.0, 0.3]        # the object's final roll, pitch, yaw [rad]; the CoM stays
  samples: 11
