# Placed by `dexmanip place models/hands/wonik_allegro/right_hand.xml --posture 'mid' --fingers ff,mf,th --object sphere`: the sphere fitted through
# the fingertips of ff, mf, th, each tip's shape tangent to it; joints by IK from that posture.
# Fit residual 0.000 mm before IK; largest joint change 0.0036 rad.
name: menagerie_allegro_sphere
hand: ../hands/wonik_allegro/right_hand.xml
object:
  shape: sphere
  position: [0.011639719102138246, -0.022040529471968086, 0.08932169598455036]
  radius: 0.029167255757654692
contacts:
- name: ff
  link: ff_tip
  point: [0.02224461948668044, -0.017968804629613287, 0.00574697942470877]
- name: mf
  link: mf_tip
  point: [0.02395389233157621, 0.015617685049605335, 0.005746978709811724]
- name: th
  link: th_tip
  point: [-0.01506287254866559, -0.024740757008141726, -0.00342543744347834]
joints:
  ff: [2.0172838409999615e-05, 0.7102115620946322, 0.7645988090839627, 0.6918549430340143]
  mf: [-2.6558219020581164e-05, 0.7102104833112086, 0.7646011030086398, 0.691851349889265]
  rf: [0.0, 0.7070000000000001, 0.7675000000000001, 0.6955]
  th: [0.8311114743085781, 0.5288945403056414, 0.726288788962815, 0.7757613367071022]
model: hard_finger
reference_point: com
surface_tolerance: 0.0001
ik_tolerance: 1.0e-06
