# Seed 002, Training Phantom 2 (its Tables 1–2): three 5 mm and three 8 mm stiff spherical inclusions
# 5 mm deep, and four healthy (inclusion-free) sites. As in Training Phantom 1, 5 mm of silicone covers
# each inclusion (depth_m is the centre's: 5 + 2.5 and 5 + 4 mm; an 8 mm sphere centred 5 mm deep
# would all but break the surface) in a 35 kPa gel 40 mm thick.
description: Seed 002 Training Phantom 2, 5 mm and 8 mm inclusions at 5 mm depth and healthy sites
pose:
  position_m: [0.5, 0.0, 0.0]
  yaw_rad: 0.0
shape:
  kind: block
  size_m: [0.12, 0.18]
  thickness_m: 0.04
layers:
  - {thickness_m: 0.04, youngs_modulus_pa: 35000.0}
friction_coefficient: 0.3
inclusions:
  - {label: 5mm, center_xy_m: [-0.035, -0.05], depth_m: 0.0075, diameter_m: 0.005}
  - {label: 5mm, center_xy_m: [-0.035, 0.0], depth_m: 0.0075, diameter_m: 0.005}
  - {label: 5mm, center_xy_m: [-0.035, 0.05], depth_m: 0.0075, diameter_m: 0.005}
  - {label: 8mm, center_xy_m: [0.0, -0.05], depth_m: 0.009, diameter_m: 0.008}
  - {label: 8mm, center_xy_m: [0.0, 0.0], depth_m: 0.009, diameter_m: 0.008}
  - {label: 8mm, center_xy_m: [0.0, 0.05], depth_m: 0.009, diameter_m: 0.008}
free_sites:
  - {label: none, center_xy_m: [0.035, -0.06]}
  - {label: none, center_xy_m: [0.035, -0.02]}
  - {label: none, center_xy_m: [0.035, 0.02]}
  - {label: none, center_xy_m: [0.035, 0.06]}
grid_resolution_m: 0.001
cloud_spacing_m: 0.002
