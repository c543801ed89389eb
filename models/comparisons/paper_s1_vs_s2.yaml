# The seed paper's comparison: grasp S1 (contacts on the sphere's equator) against S2 (contacts at height
# r/2), ranked by the linear-velocity metric along the vertical task direction, as the paper's planner would.
# `dexmanip compare models/comparisons/paper_s1_vs_s2.yaml --task-direction 1 0 0` ranks them for a
# horizontal task instead.
name: paper_s1_vs_s2
metric: velocity
task_direction: [0.0, 0.0, 1.0]          # world (palm) frame
# In S2 (joints from IK, see paper_s2.yaml) each finger's link 3 reaches its contact from inside the
# sphere: its centre line dips 0.534 mm into it, so its 2.5 mm-radius collision cylinder is 3.034 mm deep.
# 3.1 mm accepts that (a warning still says so); with the default tolerance (0.2 mm) S2 is colliding.
penetration_tolerance: 3.1e-3
sets:
  - ../grasps/paper_s1.yaml
  - ../grasps/paper_s2.yaml
