# Scales (the file's units times the scale are metres) for the test meshes, chosen so that each
# object is 40-80 mm across, as an RG2 can grasp it.
mug.obj: 0.6
bunny.obj: 0.04
duck.obj: 0.04
teddy.obj: 0.07
shape_sorter.obj: 0.15
