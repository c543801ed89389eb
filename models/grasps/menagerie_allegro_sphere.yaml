# Placed by `dexmanip place models/hands/wonik_allegro/right_hand.xml --posture 'mid' --object sphere`: the sphere fitted through
# the pads of ff, mf, th; joints by IK from that posture.
# Fit residual 0.000 mm before IK; largest joint change 0.0000 rad.
name: menagerie_allegro_sphere
hand: ../hands/wonik_allegro/right_hand.xml
object:
  shape: sphere
  position: [0.01255292927052141, -0.022133568900757603, 0.0959555853325286]
  radius: 0.0360602098085564
contacts:
- name: ff
  link: ff_tip
  point: [0.023786004832211195, -0.02468058509850243, 0.011199706458417225]
- name: mf
  link: mf_tip
  point: [0.026172703994769276, 0.022133568900757596, 0.011199706458417181]
- name: th
  link: th_tip
  point: [-0.012382810234135734, -0.03352942333545082, -0.004773103071861781]
joints:
  ff: [0.0, 0.7070000000000001, 0.7675000000000001, 0.6955]
  mf: [0.0, 0.7070000000000001, 0.7675000000000001, 0.6955]
  rf: [0.0, 0.7070000000000001, 0.7675000000000001, 0.6955]
  th: [0.8294999999999999, 0.529, 0.7274999999999999, 0.7785000000000001]
model: hard_finger
reference_point: com
surface_tolerance: 0.0001
ik_tolerance: 1.0e-06
