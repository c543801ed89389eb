# Three four-fingertip contact sets of the Allegro hand on the ball of allegro_sphere.yaml, compared for
# pushing the ball out of the palm (+x). The ranking depends on the task: along +x `reach_over` wins,
# while `dexmanip compare models/comparisons/allegro_contact_sets.yaml --task-direction 0 0 1` (lifting
# the ball along the fingers) puts `low_wrap` first and `reach_over` last.
# Points are on the 47 mm pad-centre sphere (see allegro_sphere.yaml), as (azimuth, elevation) seen from
# its centre in the object frame (= world axes). Joints come from IK, from the base file's ik_start.
name: allegro_contact_sets
base: ../grasps/allegro_sphere.yaml
metric: velocity
task_direction: [1.0, 0.0, 0.0]
sets:
  - name: opposing_pairs                 # the base grasp as it is
    file: ../grasps/allegro_sphere.yaml
  - name: reach_over                     # fingers reach over the top towards the palm
    contacts:
      - {name: index, link: link_3.0_tip, point: [-0.0159569170163, 0.0394947555282, 0.0198630583018], offset: [0, 0, 0]}    # (112, 25) deg
      - {name: middle, link: link_7.0_tip, point: [-0.0220114138218, 0.00153918799493, 0.0414985368644], offset: [0, 0, 0]}  # (176, 62) deg
      - {name: ring, link: link_11.0_tip, point: [0.000663606789824, -0.0380180075269, 0.0276259068577], offset: [0, 0, 0]}   # (271, 36) deg
      - {name: thumb, link: link_15.0_tip, point: [-0.00331956661244, 0.0188261977782, -0.0429366365092], offset: [0, 0, 0]}  # (100, -66) deg
  - name: low_wrap                       # index and ring on the equator, thumb further under the ball
    contacts:
      - {name: index, link: link_3.0_tip, point: [0.0, 0.047, 0.0], offset: [0, 0, 0]}                                         # (90, 0) deg
      - {name: middle, link: link_7.0_tip, point: [-0.0297520444133, -0.0052460881613, 0.0360040888266], offset: [0, 0, 0]}   # (190, 50) deg
      - {name: ring, link: link_11.0_tip, point: [-0.00651624474879, -0.0463654905892, 0.00409631990914], offset: [0, 0, 0]}  # (262, 5) deg
      - {name: thumb, link: link_15.0_tip, point: [-0.00211234240979, 0.0119796891055, -0.0453985138356], offset: [0, 0, 0]}  # (100, -75) deg
