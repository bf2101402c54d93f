pybullet_random_urdf_004.obj: 0.015
