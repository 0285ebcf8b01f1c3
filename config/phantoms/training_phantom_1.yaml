# Seed 002, Training Phantom 1 (its Tables 1–2): three 10 mm stiff spherical inclusions 12 mm deep and
# four inclusion-free sites in a flat silicone slab. The seed's depth is read as the silicone over the
# inclusion (its top 12 mm below the surface; depth_m here is the centre's, 12 + 5 mm), and the slab
# is a soft 35 kPa gel 40 mm thick, so that the seed's deepest press (A_z = 10 mm) stays under the
# force limit.
description: Seed 002 Training Phantom 1, 10 mm inclusions at 12 mm depth and inclusion-free sites
pose:
  position_m: [0.5, 0.0, 0.0]
  yaw_rad: 0.0
shape:
  kind: block
  size_m: [0.10, 0.18]
  thickness_m: 0.04
layers:
  - {thickness_m: 0.04, youngs_modulus_pa: 35000.0}
friction_coefficient: 0.3
inclusions:
  - {label: 10mm, center_xy_m: [-0.02, -0.05], depth_m: 0.017, diameter_m: 0.010}
  - {label: 10mm, center_xy_m: [-0.02, 0.0], depth_m: 0.017, diameter_m: 0.010}
  - {label: 10mm, center_xy_m: [-0.02, 0.05], depth_m: 0.017, diameter_m: 0.010}
free_sites:
  - {label: none, center_xy_m: [0.025, -0.06]}
  - {label: none, center_xy_m: [0.025, -0.02]}
  - {label: none, center_xy_m: [0.025, 0.02]}
  - {label: none, center_xy_m: [0.025, 0.06]}
grid_resolution_m: 0.001
cloud_spacing_m: 0.002
