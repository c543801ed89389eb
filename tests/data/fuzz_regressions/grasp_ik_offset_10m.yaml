# fuzz regression: a 10 m contact offset on the thumb. Expected: UnreachableContact, not LinAlgError from the IK.
name: allegro_sphere
hand: allegro_right
object:
  shape: sphere
  radius: 0.047
  position: [0.060, 0.0, 0.060]
  orientation_rpy: [0.0, 0.0, 0.0]
contacts:                                  # points on the object, object frame [m]
  - {name: index, link: link_3.0_tip, point: [0.0, 0.0468211508103, 0.00409631990914], offset: [0, 0, 0]}
  - {name: middle, link: link_7.0_tip, point: [-0.0269580925085, 0.0, 0.0385001460816], offset: [0, 0, 0]}
  - {name: ring, link: link_11.0_tip, point: [-0.0145688494033, -0.040027584763, 0.0198630583018], offset: [0, 0, 0]}
  - {name: thumb, link: link_15.0_tip, point: [0.00577102678654, 0.00577102678654, -0.0462859643916], offset: [10, 0, 0]}
ik_start:                                  # [rad], by finger, in chain order
  index: [0.0, 0.1, 1.1, 1.1]
  middle: [0.0, -0.1, 0.5, 1.6]
  ring: [0.3, -0.1, 0.9, 1.3]
  thumb: [1.396, 0.3, 1.2, 0.3]
model: paper
reference_point: com
