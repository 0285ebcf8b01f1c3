# ROS 2 params file for Bayesian exploration of palpation actions (seed 002): the `explorer` node and
# `palpation explore` (the in-process path) read this same section. Units are in the names.
explorer:
  ros__parameters:
    # --- the point-palpation action (seed: 3 s around a start pose over a site) ---
    duration_s: 3.0
    time_samples: 35                   # tactile images per palpation (seed: 35 over 3 s)
    channel: normal                    # normal | shear_x | shear_y | all
    # Seed Table 2, "exploration experiments". Angular frequencies in rad/s (see README / rig.py).
    a_rx_range_rad: [-0.17453292519943295, 0.17453292519943295]    # ±π/18
    a_ry_range_rad: [-0.17453292519943295, 0.17453292519943295]
    a_z_range_m: [0.002, 0.01]
    omega_rx_range_rad_s: [1.0, 3.0]
    omega_ry_range_rad_s: [1.0, 3.0]
    omega_z_range_rad_s: [0.5, 2.0]
    action_seed: 0                     # draws each 'on' parameter of the 64 on/off actions in its range
    # --- execution by the follower ---
    press_depth_m: 0.002               # start pose: this far below the surface (A_z adds to it)
    approach_height_m: 0.005           # descend from this far above the surface
    approach_s: 0.4
    settle_s: 0.1
    retreat_s: 0.2
    retreat_height_m: 0.01
    force_limit_n: 15.0                # contact force above this aborts the action and retreats
    site_jitter_m: 0.001               # placement repeatability (SD, x and y) between palpations
    depth_jitter_m: 0.0002             # SD of the start depth between palpations
    timestep_s: 0.002                  # physics tick (2 ms: same readings as 1 ms within 0.3 %, twice as fast)
    # Operational-space PD through the pad Jacobian (gravity compensation is the arm's)
    kp_linear_n_per_m: 3000.0
    kd_linear_ns_per_m: 90.0
    kp_angular_nm_per_rad: 60.0
    kd_angular_nms_per_rad: 2.0
    kp_nullspace_nm_per_rad: 5.0
    kd_nullspace_nms_per_rad: 1.0
    # --- the analysis ---
    samples: 20                        # palpations per (class, action)
    train_fraction: 0.6                # per (class, action); the rest is held out (seed: 60/40)
    seed: 0
    workers: 1                         # processes generating simulated palpations
