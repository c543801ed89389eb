# example-robot-data's right Allegro hand holding a ball with four fingertips.
# Units: metres and radians. World frame = the hand's palm frame (palm_link): the fingers extend along +z
# and flex towards +x, the palm faces +x.
#
# The contacts are the tip frames link_N_tip (`offset: [0, 0, 0]`: the frame's origin touches, not the
# pad point dexmanip would find on the fingertip geometry), which sit at the centres of the 12 mm-radius
# fingertip pads. The sphere below (radius 47 mm) is therefore the locus of the pad centres on a ball of radius
# 35 mm: a pad centre on it means the pad touches the ball. Checking the fingers' link centre lines against
# this 47 mm sphere keeps them about a pad radius away from the real ball (dexmanip.collision); they do
# stay outside it (the closest approach is the fingertip itself). The ball clears the palm by 42 mm.
#
# Contacts, as (azimuth, elevation) seen from the ball's centre in the object frame (= world axes):
# index (90, 5) deg on the +y side, ring (250, 25) deg on the -y side, middle (180, 55) deg on top
# towards the palm, thumb (45, -80) deg underneath: two opposing pairs. Joints come from IK; each finger
# has 4 joints for a 3-D contact point, so the chain is redundant and ik_start picks the posture
# (thumb rotated into opposition, near joint_12.0's upper limit 1.396 rad).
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
  - {name: thumb, link: link_15.0_tip, point: [0.00577102678654, 0.00577102678654, -0.0462859643916], offset: [0, 0, 0]}
ik_start:                                  # [rad], by finger, in chain order
  index: [0.0, 0.1, 1.1, 1.1]
  middle: [0.0, -0.1, 0.5, 1.6]
  ring: [0.3, -0.1, 0.9, 1.3]
  thumb: [1.396, 0.3, 1.2, 0.3]
model: paper
reference_point: com
