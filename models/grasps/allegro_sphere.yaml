# example-robot-data's right Allegro hand holding a 35 mm ball with four fingertips.
# Units: metres and radians. World frame = the hand's palm frame (palm_link): the fingers extend along +z
# and flex towards +x, the palm faces +x.
#
# The tip frames link_N_tip sit at the centres of the 12 mm-radius fingertip spheres. The joints were found
# by IK bringing those centres onto the 47 mm sphere of pad centres (a ball of 35 mm plus the pad radius);
# each contact is then the point where its fingertip sphere touches the ball (on the line between the two
# centres), and `offset` is that point in the tip frame, so the contacts move with the fingertips as the
# real contact points do. Joints are explicit (IK with these offsets reproduces them).
#
# Contacts, as (azimuth, elevation) seen from the ball's centre in the object frame (= world axes):
# index (90, 5) deg on the +y side, ring (250, 25) deg on the -y side, middle (180, 55) deg on top
# towards the palm, thumb (45, -80) deg underneath: two opposing pairs.
name: allegro_sphere
hand: allegro_right
object:
  shape: sphere
  radius: 0.035
  position: [0.060, 0.0, 0.060]
  orientation_rpy: [0.0, 0.0, 0.0]
contacts:                                  # points on the object, object frame [m]; offset: in the tip frame [m]
  - {name: index, link: link_3.0_tip, point: [0.0, 0.034866814433, 0.003050450996], offset: [0.001197938954, -0.011808153737, 0.001769872195]}
  - {name: middle, link: link_7.0_tip, point: [-0.020075175272, 0.0, 0.02867032155], offset: [0.007148952342, 0.0, 0.009638074518]}
  - {name: ring, link: link_11.0_tip, point: [-0.010849143173, -0.029807775887, 0.014791639161], offset: [0.001694152611, 0.008644589707, 0.008148675704]}
  - {name: thumb, link: link_15.0_tip, point: [0.004297573139, 0.004297573139, -0.034468271355], offset: [0.002641743751, -0.001664673534, 0.011586632469]}
joints:                                   # [rad], by finger, in chain order
  index: [-0.040182421022, 0.086731431634, 1.118826977599, 1.117013141074]
  middle: [0.0, -0.099294442741, 0.446461726533, 1.545365950787]
  ring: [0.228261414176, -0.080042310886, 0.927172209064, 1.31392210574]
  thumb: [1.385465501043, 0.326344741754, 1.195787804872, 0.312134025514]
ik_start:                                 # where IK starts when a comparison or sweep moves the contacts
  index: [0.0, 0.1, 1.1, 1.1]
  middle: [0.0, -0.1, 0.5, 1.6]
  ring: [0.3, -0.1, 0.9, 1.3]
  thumb: [1.396, 0.3, 1.2, 0.3]
model: paper
reference_point: com
