# Params file for `palpation examine`: surface coverage and the inclusion map from a palpation bag.
# The pad (rows, cols, taxel_pitch_m) and the default phantom come from teleop.yaml's /** section.
# Units are in the names: m, N.
examine:
  ros__parameters:
    pose_topic: /follower/ee_pose          # geometry_msgs/msg/PoseStamped, the pad (tool) pose in the world
    taxel_topic: /tactile/forces           # Image 32FC3 rows × cols × [normal, shear_x, shear_y]; or /tactile/taxels
    grid_resolution_m: 0.001               # cell size of the coverage and inclusion maps on the top face
    contact_threshold_n: 0.02              # a taxel touches when its normal force exceeds this (5× the skin noise)
    press_threshold_n: 1.0                 # readings enter the inclusion map when the pad presses this hard in total
    max_press_speed_m_s: 0.005             # ... and moves along the phantom's z slower than this (pose/taxel skew)
    map_smoothing_m: 0.0015                # Gaussian width of the normalised convolution of the map
    background_window_m: 0.04              # the "surroundings": a median over this square window
    inclusion_contrast: 1.3                # stiffer than the surroundings by this factor -> an inclusion candidate
    min_inclusion_area_m2: 0.00002         # smaller stiff patches (20 mm² at 1 mm cells) are noise

# The Gaussian-process stiffness map (palpation_ros/examination/stiffness_map.py), the same offline
# (`palpation examine`) and live. It reads the examine section's topics and gating (press_threshold_n,
# max_press_speed_m_s), its inclusion_contrast and min_inclusion_area_m2.
stiffness_map:
  ros__parameters:
    resolution_m: 0.002                    # map cells: the readings are aggregated into them, the GP's inputs
    tile_cells: 12                         # the GP is fitted per tile of this many cells a side ...
    margin_cells: 5                        # ... on the cells within this many of it (> 3 length scales)
    length_scale_m: 0.003                  # Matérn 5/2 over the surface (x, y), of the log modulus ratio
    prior_std: 0.5                         # its prior standard deviation where nothing was felt (log ratio)
    reading_noise: 0.05                    # one taxel reading's log-modulus noise, averaged over a cell's readings
    cell_noise: 0.03                       # per-cell error more readings do not average out (log ratio)
    min_indentation_m: 0.0005              # taxels pressed less than this are left out (p ~ 0, all noise)
    detection_probability: 0.5             # cells with P(ratio > inclusion_contrast) >= this form the inclusions
    fit_window_m: 0.015                    # the size/depth fit uses the cells within this of the region's centroid
    diameter_range_m: [0.003, 0.02]        # the fit's bounds on the diameter
    max_cover_m: 0.015                     # and on the silicone over the inclusion
