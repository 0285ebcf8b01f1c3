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
