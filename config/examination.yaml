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
    tile_cells: 8                          # the GP is fitted per tile of this many cells a side ...
    margin_cells: 4                        # ... on the cells within this many of it (2.7 length scales)
    length_scale_m: 0.003                  # Matérn 5/2 over the surface (x, y), of the log modulus ratio
    prior_std: 0.5                         # its prior standard deviation where nothing was felt (log ratio)
    reading_noise: 0.05                    # one taxel reading's log-modulus noise, averaged over a cell's readings
    cell_noise: 0.03                       # per-cell error more readings do not average out (log ratio)
    min_indentation_m: 0.0005              # taxels pressed less than this are left out (p ~ 0, all noise)
    gain_prior_n: 5.0                      # a taxel's flat-field gain starts at 1, its readings' after this force (N)
    detection_probability: 0.5             # cells with P(ratio > candidate_contrast) >= this form the candidates
    fit_window_m: 0.015                    # the size/depth fit uses the cells within this of the region's centroid
    diameter_range_m: [0.003, 0.02]        # the fit's bounds on the diameter
    max_cover_m: 0.015                     # and on the silicone over the inclusion
    # P(ratio > this) is the map's P(inclusion), and its level set the examiner's acquisition. Chosen on
    # generator seeds 2-3 (20 phantoms, 31 inclusions; the records of adaptive runs re-mapped): 1.3
    # found 29 (5.4 mm under 6.9 and 7.7 mm missed, their means peaking at 1.21-1.24x), 1.2 found 30
    # with no false one on any phantom, 1.15 all 31 with 4 false on 3 phantoms. (The examine section's
    # 1.3 is the older smoothed map's.) It stays the map's P(inclusion) and the examiner's level set.
    inclusion_contrast: 1.2
    # The inclusions are tested region by region (docs/examination.md, "The region test"): regions likely
    # stiffer than candidate_contrast are candidates, and one is an inclusion when the forward model's
    # fitted sphere explains at least min_explained of its cells' chi-square about the background. On
    # generator seeds 8-15 (80 phantoms) and the 24 of seeds 16-40 with a 5-7 mm sphere under >= 7.5 mm
    # (adaptive runs, records re-mapped; the acquisition is unchanged, so they are the examinations' own
    # reports): the true ones' fits explained 0.83-0.99, the false candidates' (edges, corners) <= 0.61.
    # Found 217/218, 42/43 of the 5-7 mm under 7.5-10 mm, no false; the 1.2 threshold 208 and 33, no
    # false; a plain 1.1 threshold 216 and 42 with 4 false on 4 phantoms. Candidates from 1.05 found
    # 218 and 43, no false, but with 22 false candidates for the test to reject against 1.1's 4.
    candidate_contrast: 1.1
    min_explained: 0.7

# The examiner (palpation_ros/examiner/; docs/examination.md, "Adaptive examination"):
# palpates a phantom it knows from the wrist camera's cloud, maps it with the stiffness map above,
# and reports. `palpation bench examine` runs its strategies side by side.
examiner:
  ros__parameters:
    # The surface from the cloud (examiner/surface.py), in the phantom's frame.
    surface_resolution_m: 0.001            # lattice of the height and normal fits
    surface_fit_radius_m: 0.004            # each node's plane through the cloud points this near (2 mm voxels)
    surface_min_points: 6                  # fewer points in reach: off the cloud
    surface_max_gap_m: 0.003               # no cloud point this near: off the cloud (a voxel and a half)
    surface_edge_band_m: 0.001             # ... and this much of its rim: a max gap beyond the last points (measured)
    surface_raised_m: 0.0003               # the top: raised this above the flat base around it (a dome's cap)
    # Paths (examiner/palpations.py), executed by the follower's replay mode (config/teleop.yaml:
    # force regulation to replay_force_target_n, replay_force_limit_n abort).
    lift_m: 0.004                          # a touch starts and ends this far over the surface, along its normal
    travel_clearance_m: 0.008              # between touches the pad travels this over the highest surface ...
    travel_corridor_m: 0.02                # ... within this of its way (the arm lags 15 mm off the line, 7 mm low)
    travel_speed_m_s: 0.05                 # ... at this speed
    dwell_s: 0.2                           # over a touch before going down: the arm catches up with its travel
    descend_speed_m_s: 0.01                # down along the normal (the regulation adds its own; faster bounced)
    slide_speed_m_s: 0.03                  # a slide's speed: at 100 Hz readings 0.3 mm apart
    press_hold_s: 0.6                      # a press is held this long (the regulation settles in ~0.3-0.5 s)
    path_period_s: 0.05                    # pose spacing of the paths (the replay's 20 Hz)
    initial_strain: 0.1                    # indentation / thickness at the target force before a press measured it
    settle_s: 0.05                         # simulated after each path before the next is planned
    # Adaptive: the coarse pass, then presses where the map is unsure.
    pad_overhang_m: 0.006                  # slides and presses may carry the pad this far over the top's edge
    candidate_step_m: 0.002                # lattice of the press centres considered
    p_low: 0.05                            # a cell is classified when P(inclusion) < p_low ...
    p_high: 0.95                           # ... or > p_high,
    resolved_std: 0.05                     # ... or its posterior std is down to this (the map's floor: cell_noise)
    straddle_beta: 1.96                    # the straddle acquisition: beta * std - |mean - log(inclusion_contrast)|
    presses_per_round: 2                   # presses chosen per map update
    max_presses: 12                        # at most this many presses after the coarse pass
    time_budget_s: 80.0                    # simulated; no new round after this (half the learned path's 172 s)
    # Learned: the shipped path, rolled out from the first window of a fresh demonstration (a seed it never saw).
    learned_model: models/path_tcn.pt
    learned_demo_phantom: silicone_block
    learned_demo_seed: 100
    learned_demo_s: 16.0
