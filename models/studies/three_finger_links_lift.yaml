# Which proximal and distal link lengths (l2, l3) of the built-in hand lift the 20 mm sphere along +z
# fastest? 8 x 8 = 64 designs with l2, l3 in [20, 45] mm; each design rebuilds the hand (its xacro moves
# the finger bases with the links: r - (l2 cos30 + l3 cos120) from the palm centre) and sweeps a 5 x 5 grid
# of contact points per finger around S1 (models/sweeps/three_finger_design_base.yaml). The sphere stays
# where S1 holds it (centre 52.3 mm above the palm). Objective: the best candidate's M_v(+z) [m^2].
#   dexmanip study models/studies/three_finger_links_lift.yaml -o out/studies/links_lift_z
#   dexmanip plot-study out/studies/links_lift_z -o links_lift_z.png --x l2 --y l3
name: three_finger_links_lift_z
base: {sweep: ../sweeps/three_finger_design_base.yaml}
task_direction: [0.0, 0.0, 1.0]
objective: best
top_k: 5
variables:
  l2: {grid: {start: 0.020, stop: 0.045, num: 8}, units: m}
  l3: {grid: {start: 0.020, stop: 0.045, num: 8}, units: m}
