# Three four-fingertip contact sets of the Allegro hand on the 35 mm ball of allegro_sphere.yaml, compared
# for pushing the ball out of the palm (+x). The ranking depends on the task:
# `dexmanip compare models/comparisons/allegro_contact_sets.yaml --task-direction 0 0 1` (lifting the ball
# along the fingers) orders them differently.
# Each set's contacts are where its fingertip spheres touch the ball, found as in allegro_sphere.yaml (IK
# of the pad centres onto the 47 mm sphere from the base's ik_start), with explicit joints.
name: allegro_contact_sets
base: ../grasps/allegro_sphere.yaml
metric: velocity
task_direction: [1.0, 0.0, 0.0]
# example-robot-data's collision box of each distal link (link_N) is 27.5 mm wide, wider than the 24 mm
# fingertip sphere on top of it: where a fingertip touches the ball off its axis, the box's edge reaches a
# few mm into the ball (dexmanip analyze says how far). 4 mm accepts that crude geometry.
penetration_tolerance: 4.0e-3
sets:
  - name: opposing_pairs                 # the base grasp as it is
    file: ../grasps/allegro_sphere.yaml
  - name: reach_over
    contacts:
      - {name: index, link: link_3.0_tip, point: [-0.011882810544, 0.029410988159, 0.014791639161], offset: [0.002256355627, -0.008318582912, 0.008349253717]}
      - {name: middle, link: link_7.0_tip, point: [-0.016391478378, 0.001146203826, 0.03090316575], offset: [0.009166413542, -0.000620178906, 0.007719601084]}
      - {name: ring, link: link_11.0_tip, point: [0.000494175269, -0.028311282201, 0.02057248383], offset: [0.007061110882, 0.008883121171, 0.003902674898]}
      - {name: thumb, link: link_15.0_tip, point: [-0.00247201769, 0.014019508984, -0.031974091017], offset: [0.000211916867, 0.003665103867, 0.011424627122]}
    joints:
      index: [-0.24656259782, -0.156269515242, 1.064874912936, 1.15389690717]
      middle: [0.040494967457, -0.022733377122, 0.372390806232, 1.434895238169]
      ring: [0.214767107591, 0.153942879269, 0.670145555904, 1.031160829131]
      thumb: [1.345815022511, 0.193113135454, 1.275559124433, 0.316537191725]
  - name: low_wrap
    contacts:
      - {name: index, link: link_3.0_tip, point: [0.0, 0.035, 0.0], offset: [0.000417707036, -0.011948490773, 0.001029120534]}
      - {name: middle, link: link_7.0_tip, point: [-0.022155777755, -0.003906661397, 0.026811555509], offset: [0.00559741807, 0.002617813483, 0.010286688656]}
      - {name: ring, link: link_11.0_tip, point: [-0.004852522685, -0.034527492992, 0.003050450996], offset: [-0.000585346122, 0.011595999871, 0.003031527159]}
      - {name: thumb, link: link_15.0_tip, point: [-0.001573020943, 0.008921045079, -0.03380740392], offset: [-0.000391572154, 0.000380631296, 0.011987568188]}
    joints:
      index: [-0.031274087839, 0.103601831736, 1.165247054665, 1.143914922799]
      middle: [-0.171727858644, -0.137940188074, 0.499325213299, 1.613692173353]
      ring: [0.053538330788, 0.054601483237, 1.066962284504, 1.376363607521]
      thumb: [1.292101699913, 0.312857738406, 1.263046840494, 0.390251564756]
