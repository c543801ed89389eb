# Placed by `dexmanip place models/hands/shadow_hand/right_hand.xml --posture 'grasp hard' --keyframes
# models/hands/shadow_hand/keyframes.xml --model paper --object sphere`: the sphere fitted through the pads of
# rh_ffdistal, rh_mfdistal, rh_rfdistal, rh_lfdistal, rh_thdistal, then it and the joints solved together so that
# each tip's shape is tangent to it. The first fit missed the pads by 0.342 mm; largest joint change 0.4738 rad.
# clean (tolerance 0.200 mm, geometry); deepest: finger 'rh_lfdistal': link rh_lfdistal touches the object (|d| =
# 0.000 um, geometry rh_lfdistal_geom1).
name: shadow_sphere
hand: ../hands/shadow_hand/right_hand.xml
object:
  shape: sphere
  position: [0.3988356166549976, -0.0006853965224400123, 0.06442735189289574]
  radius: 0.03699110836703801
contacts:
- name: rh_ffdistal
  link: rh_ffdistal
  point: [0.0011966400850262349, -0.01968218950859635, -0.031297309259368515]
- name: rh_mfdistal
  link: rh_mfdistal
  point: [-0.0007549755964538218, 0.0007733638483220928, -0.03697531633980719]
- name: rh_rfdistal
  link: rh_rfdistal
  point: [-0.0007065122669225321, 0.019130928106570227, -0.031652022501253776]
- name: rh_lfdistal
  link: rh_lfdistal
  point: [-0.017278289875333808, 0.029766951331649735, -0.013554755830522403]
- name: rh_thdistal
  link: rh_thdistal
  point: [-0.03418376603900114, -0.00968884755604103, -0.010292641577776533]
joints:
  rh_ffdistal: [-0.08834857127028686, -0.5231622317918517, -0.31362831700501653, 1.104295520022778,
    0.23787929431399865, 0.23787929431399865]
  rh_mfdistal: [-0.08834857127028686, -0.5231622317918517, -0.13687687637356288, 0.8995209644440983,
    0.48638148440882506, 0.48638148440882506]
  rh_rfdistal: [-0.08834857127028686, -0.5231622317918517, 0.17045065370253257, 1.1589857664367997,
    0.14933976417485134, 0.14933976417485134]
  rh_lfdistal: [-0.08834857127028686, -0.5231622317918517, 0.2893530491245158, -0.34904630866822695,
    0.9501681891499034, 0.4067939316103453, 0.4067939316103453]
  rh_thdistal: [-0.08834857127028686, -0.5231622317918517, 0.05901200223907319, 1.1813843150038863,
    0.19409279310653732, 0.5578911582169086, 0.24803840486915332]
model: paper
reference_point: com
surface_tolerance: 0.0001
ik_tolerance: 1.0e-06
