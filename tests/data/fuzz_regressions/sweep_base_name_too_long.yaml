# fuzz regression: a base grasp file name longer than the system's NAME_MAX (255 bytes): Path.is_file()
# raised OSError (ENAMETOOLONG); now a GraspSpecError naming the field base
base: ../grasps/xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx.yaml
regions: {c1: {azimuth_deg: [160.0, 200.0], elevation_deg: [-30.0, 30.0], grid: [2, 2]}}
