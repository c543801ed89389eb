# Problem 2 on MuJoCo Menagerie's right Allegro hand (MJCF): the three fingertips of
# menagerie_allegro_sphere.yaml (index, middle, thumb) push its 29 mm ball along +x, maximising M_v(+x) [m^2].
# Each contact touches with its fingertip's real shape (the MJCF's colliding geom), rolling over it: the
# contact is the shape's point closest to the ball (coal), held on the surface by the shape's signed distance
# d = 0, and every other colliding geom of the hand stays out of the ball and apart between fingers (one
# collision model: dexmanip.geometry_collision). Force closure with mu = 0.5. MuJoCo's mj_geomDistance checks
# the best grasp in tests/test_contact_truth.py.
name: menagerie_allegro_push_x
base: ../grasps/menagerie_allegro_sphere.yaml
metric: velocity
task_direction: [1.0, 0.0, 0.0]
constraints:
  stability: force_closure
  friction: 0.5
  min_quality: 0.0
  finger_collisions: true
  penetration_tolerance: 0.0
seed: 0
starts: 6
samples_per_contact: 12
manifold_samples: 24
recombinations: 2
cone_edges: 8
