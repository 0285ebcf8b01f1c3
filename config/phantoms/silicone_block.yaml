# Seed 000's phantom: two 1 cm layers of Shore 2A silicone (15 × 15 cm), two hard lumps between them,
# paper on top to help the sensor slide. Phantom frame: origin at the centre of the base, x the
# repetition direction, y the stroke direction, z up (the contact normal).
description: Seed 000 silicone block, two layers, two hard lumps between the layers
pose:
  position_m: [0.5, 0.0, 0.0]   # phantom frame origin in the follower's world
  yaw_rad: 0.0
shape:
  kind: block
  size_m: [0.15, 0.15]          # along x, along y
  thickness_m: 0.02
layers:                         # top to bottom; the last layer fills the remaining thickness
  - {thickness_m: 0.01, youngs_modulus_pa: 60000.0}
  - {thickness_m: 0.01, youngs_modulus_pa: 60000.0}
friction_coefficient: 0.3       # paper on silicone
inclusions:                     # depth is from the surface to the inclusion's centre
  - {label: lump, center_xy_m: [-0.035, 0.03], depth_m: 0.010, diameter_m: 0.010}
  - {label: lump, center_xy_m: [0.03, -0.025], depth_m: 0.010, diameter_m: 0.010}
free_sites: []
grid_resolution_m: 0.001
cloud_spacing_m: 0.002
