# example-robot-data's right Allegro hand holding a 35 mm ball with four fingertips.
# Units: metres and radians. World frame = the hand's palm frame (palm_link): the fingers extend along +z
# and flex towards +x, the palm faces +x.
#
# The tip links link_N_tip carry the 12 mm-radius fingertip spheres (their frames at the centres). The joints
# are explicit: IK from the contact points (`dexmanip analyze` of this file without `joints:` gives them
# again), each fingertip sphere tangent to the ball at its contact, so the contact point on the link is
# where the sphere touches the ball. Every collision geometry of the hand is clear of the ball (the index
# contact sits at 105 deg, 20 deg: at 90 deg, 5 deg the index's distal box, 27.5 mm wide, wider than its
# 24 mm fingertip sphere, entered the ball by 1.77 mm).
#
# Contacts, as (azimuth, elevation) seen from the ball's centre in the object frame (= world axes):
# index (105, 20) deg on the +y side, ring (250, 25) deg on the -y side, middle (180, 55) deg on top
# towards the palm, thumb (45, -80) deg underneath: two opposing pairs.
name: allegro_sphere
hand: allegro_right
object:
  shape: sphere
  radius: 0.035
  position: [0.060, 0.0, 0.060]
  orientation_rpy: [0.0, 0.0, 0.0]
contacts:                                  # points on the object, object frame [m]
  - {name: index, link: link_3.0_tip, point: [-0.00851236213806, 0.0317685679917, 0.0119707050164]}
  - {name: middle, link: link_7.0_tip, point: [-0.0200751752723, 2.45849991395e-18, 0.0286703215501]}
  - {name: ring, link: link_11.0_tip, point: [-0.0108491431727, -0.0298077758874, 0.0147916391609]}
  - {name: thumb, link: link_15.0_tip, point: [0.00429757313891, 0.00429757313891, -0.0344682713554]}
joints:                                   # [rad], by finger, in chain order
  index: [-0.15523783864, -0.0986099214857, 1.07919693282, 1.15363894856]
  middle: [0.0, -0.100866342031, 0.450051718313, 1.54196953508]
  ring: [0.228261414175, -0.0796411079962, 0.926314002856, 1.31504989056]
  thumb: [1.38612012301, 0.325799965362, 1.1948291472, 0.31365380651]
ik_start:                                 # where IK starts when a comparison or sweep moves the contacts
  index: [0.0, 0.1, 1.1, 1.1]
  middle: [0.0, -0.1, 0.5, 1.6]
  ring: [0.3, -0.1, 0.9, 1.3]
  thumb: [1.396, 0.3, 1.2, 0.3]
model: paper
reference_point: com
