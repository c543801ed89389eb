# The Shadow hand (MuJoCo Menagerie MJCF, J1/J2 coupled by tendons: 20 independent coordinates) holding the
# 35.7 mm ball of shadow_sphere.yaml with five, four, three and two of its fingertip pads, ranked by how fast
# it can lift the ball (M_v along +z, world = the MJCF world frame). Each smaller set keeps the base's pad
# points; IK (in the independent coordinates) starts from the base's joints.
# `dexmanip compare models/comparisons/shadow_contact_sets.yaml --task-direction 1 0 0` ranks them for a push.
name: shadow_contact_sets
metric: velocity
task_direction: [0.0, 0.0, 1.0]
base: ../grasps/shadow_sphere.yaml
sets:
- {name: five_fingers, file: ../grasps/shadow_sphere.yaml}
- name: four_no_little
  contacts:
  - name: rh_ffdistal
    link: rh_ffdistal
    point: &id001 [0.01834166802689918, -0.027137125829959793, -0.01424262520861662]
  - name: rh_mfdistal
    link: rh_mfdistal
    point: &id002 [0.020738762860765238, 0.0013354073784119119, -0.029048462253479027]
  - name: rh_rfdistal
    link: rh_rfdistal
    point: [0.0238153005713918, 0.018092765111266968, -0.019523730854423143]
  - name: rh_thdistal
    link: rh_thdistal
    point: &id003 [-0.014557699342709009, -0.03208032378975018, 0.005883788961651062]
- name: tripod
  contacts:
  - name: rh_ffdistal
    link: rh_ffdistal
    point: *id001
  - name: rh_mfdistal
    link: rh_mfdistal
    point: *id002
  - name: rh_thdistal
    link: rh_thdistal
    point: *id003
- name: pinch
  contacts:
  - name: rh_ffdistal
    link: rh_ffdistal
    point: *id001
  - name: rh_thdistal
    link: rh_thdistal
    point: *id003
