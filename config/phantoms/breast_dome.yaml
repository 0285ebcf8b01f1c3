# A curved, breast-like phantom: a soft dome on a thin base, with seed 002's abdominal-phantom classes
# (two 15 mm inclusions 12 mm deep, two inclusion-free sites). As in the training phantoms the depth is
# the silicone over the inclusion (depth_m is the centre's, 12 + 7.5 mm). Surface height over the base:
# base + height · (1 − (r/R)²)² inside radius R, so the slope stays under about 30°.
description: Curved breast-like dome, 15 mm inclusions at 12 mm depth and inclusion-free sites
pose:
  position_m: [0.5, 0.0, 0.0]
  yaw_rad: 0.0
shape:
  kind: dome
  size_m: [0.20, 0.20]
  thickness_m: 0.01             # the flat base under the dome
  dome_radius_m: 0.085
  dome_height_m: 0.03
layers:
  - {thickness_m: 0.04, youngs_modulus_pa: 40000.0}
friction_coefficient: 0.3
inclusions:
  - {label: 15mm, center_xy_m: [-0.02, -0.025], depth_m: 0.0195, diameter_m: 0.015}
  - {label: 15mm, center_xy_m: [0.025, 0.03], depth_m: 0.0195, diameter_m: 0.015}
free_sites:
  - {label: none, center_xy_m: [0.025, -0.03]}
  - {label: none, center_xy_m: [-0.025, 0.03]}
grid_resolution_m: 0.001
cloud_spacing_m: 0.002
