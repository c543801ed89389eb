# The paper's S1 grasp pushes the ball 10 mm along +x, the contacts fixed on the ball and on the fingertips:
# a straight line from the base grasp's object pose in 11 waypoints (1 mm apart). At each waypoint the
# posture follows by inverse kinematics from the previous one; M_v is taken along the direction of motion.
# Units: metres and radians. World frame = the hand's palm frame (z up).
name: push_x
base: ../grasps/paper_s1.yaml
metric: velocity                 # velocity | angular | force
path:
  to: [0.010, 0.0, 0.05232050807568877]   # the CoM's final position [m] (world frame)
  samples: 11                              # waypoints, both ends included
max_joint_step: 0.25             # [rad] largest joint change between waypoints (more: a branch jump)
penetration_tolerance: 2.0e-4    # [m] deepest accepted finger-object / finger-finger overlap
stability: force_closure         # the contacts must keep the ball in force closure (mu 0.5)
