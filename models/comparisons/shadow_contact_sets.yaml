# The Shadow hand (MuJoCo Menagerie MJCF, J1/J2 coupled by tendons: 20 independent coordinates) holding the
# 38.4 mm ball of shadow_sphere.yaml with its five fingertip pads: the placed contacts against the same
# contacts moved 5 deg up or down the ball (elevation seen from its centre) or turned 10 deg about it,
# ranked by how fast the hand can lift the ball (M_v along +z, world = the MJCF world frame). IK, in the
# hand's independent coordinates, starts from the base's joints.
# `dexmanip compare models/comparisons/shadow_contact_sets.yaml --task-direction 1 0 0` ranks them for a push.
name: shadow_contact_sets
metric: velocity
task_direction: [0.0, 0.0, 1.0]
base: ../grasps/shadow_sphere.yaml
penetration_tolerance: 0.0002
sets:
- {name: placed, file: ../grasps/shadow_sphere.yaml}
- name: up_5deg
  contacts:
  - name: rh_ffdistal
    link: rh_ffdistal
    point: [-0.004351641316, -0.027462024434, -0.026478928632]
  - name: rh_mfdistal
    link: rh_mfdistal
    point: [-0.008669505183, -0.000373013675, -0.037402323061]
  - name: rh_rfdistal
    link: rh_rfdistal
    point: [0.000886976299, 0.022786571301, -0.030890430089]
  - name: rh_lfdistal
    link: rh_lfdistal
    point: [-0.028322881155, 0.025333236308, -0.005502251443]
  - name: rh_thdistal
    link: rh_thdistal
    point: [-0.03532130093, -0.012539259649, -0.008331020208]
- name: down_5deg
  contacts:
  - name: rh_ffdistal
    link: rh_ffdistal
    point: [-0.003565905483, -0.022503459359, -0.030904884155]
  - name: rh_mfdistal
    link: rh_mfdistal
    point: [-0.002048954078, -8.8158191e-05, -0.038340934326]
  - name: rh_rfdistal
    link: rh_rfdistal
    point: [0.000664860715, 0.017080384358, -0.034380978172]
  - name: rh_lfdistal
    link: rh_lfdistal
    point: [-0.027180444154, 0.024311390178, -0.012017195715]
  - name: rh_thdistal
    link: rh_thdistal
    point: [-0.033421384097, -0.011864778532, -0.014712965205]
- name: turned_10deg
  contacts:
  - name: rh_ffdistal
    link: rh_ffdistal
    point: [0.000441255979, -0.025387237802, -0.028801504815]
  - name: rh_mfdistal
    link: rh_mfdistal
    point: [-0.005257777494, -0.001162125512, -0.038016292162]
  - name: rh_rfdistal
    link: rh_rfdistal
    point: [-0.002707584716, 0.019840880888, -0.032760367218]
  - name: rh_lfdistal
    link: rh_lfdistal
    point: [-0.031761263197, 0.019701149704, -0.0087931843]
  - name: rh_thdistal
    link: rh_thdistal
    point: [-0.031851510825, -0.018053864399, -0.011566004847]
