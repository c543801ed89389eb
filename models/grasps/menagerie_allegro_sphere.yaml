# Placed by `dexmanip place models/hands/wonik_allegro/right_hand.xml --posture 'mid' --fingers ff,mf,th --model
# hard_finger --object sphere`: the sphere fitted through the pads of ff, mf, th, then it and the joints solved
# together so that each tip's shape is tangent to it. The first fit missed the pads by 0.000 mm; largest joint
# change 0.0174 rad. clean (tolerance 0.200 mm, geometry); deepest: finger 'ff': link ff_tip touches the object
# (|d| = 0.000 um, geometry ff_tip_geom1).
name: menagerie_allegro_sphere
hand: ../hands/wonik_allegro/right_hand.xml
object:
  shape: sphere
  position: [0.00998168100821734, -0.021328506213686323, 0.09627111848064973]
  radius: 0.032089838534181084
contacts:
- name: ff
  link: ff_tip
  point: [0.02535066010949209, -0.019667247514668307, 0.0005487662157903639]
- name: mf
  link: mf_tip
  point: [0.02766812730564702, 0.01624813911504673, 0.0004800456711724771]
- name: th
  link: th_tip
  point: [-0.014403704522470064, -0.02726497033532959, -0.008883266617229588]
joints:
  ff: [0.008160883192271337, 0.6944539410306749, 0.7593106552050902, 0.6922687843651338]
  mf: [-0.010271175338467834, 0.6896362247184042, 0.7561484053276583, 0.6910071547634705]
  rf: [-6.061084930080989e-19, 0.7070000000000001, 0.7675000000000001, 0.6955]
  th: [0.8186623525051987, 0.5245659025950392, 0.72081241027936, 0.7763770595011749]
model: hard_finger
reference_point: com
surface_tolerance: 0.0001
ik_tolerance: 1.0e-06
