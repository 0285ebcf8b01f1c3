# ROS 2 params file for Bayesian exploration of palpation actions (seed 002): the `explorer` node and
# `palpation explore` (the in-process path) read this same section. Units are in the names.
explorer:
  ros__parameters:
    # --- the point-palpation action (seed: 3 s around a start pose over a site) ---
    duration_s: 3.0
    time_samples: 35                   # tactile images per palpation (seed: 35 over 3 s)
    channel: normal                    # normal | shear_x | shear_y | all
    # Seed Table 2, "exploration experiments". Angular frequencies in rad/s (see docs/exploration.md / rig.py).
    a_rx_range_rad: [-0.17453292519943295, 0.17453292519943295]    # ±π/18
    a_ry_range_rad: [-0.17453292519943295, 0.17453292519943295]
    a_z_range_m: [0.002, 0.01]
    omega_rx_range_rad_s: [1.0, 3.0]
    omega_ry_range_rad_s: [1.0, 3.0]
    omega_z_range_rad_s: [0.5, 2.0]
    action_seed: 0                     # draws each 'on' parameter of the 64 on/off actions in its range
    # --- execution by the follower (its replay parameters: follower_arm in config/teleop.yaml) ---
    press_depth_m: 0.0015              # start pose: this far below the surface (A_z adds to it)
    approach_height_m: 0.005           # descend from this far above the surface
    approach_s: 0.4
    settle_s: 0.1
    retreat_s: 0.2
    retreat_height_m: 0.01
    site_jitter_m: 0.001               # placement repeatability (SD, x and y) between palpations
    depth_jitter_m: 0.0005             # SD of the start depth: how well the soft surface is registered
    path_period_s: 0.01                # pose spacing of the palpation's timed path
    timestep_s: 0.002                  # in-process physics tick (2 ms: same readings as 1 ms within 0.3 %, twice as fast)
    # --- the analysis ---
    samples: 20                        # palpations per (class, action)
    train_fraction: 0.6                # per (class, action); the rest is held out (seed: 60/40)
    seed: 0
    # small data (exploration/small_data.py): rank the actions by B^u of the training fit with a
    # variance prior, and report cross-validated figures within the training palpations beside it
    protocol: auto                     # auto | split | small; auto: small when an action has < small_below
    small_below: 5                     #   training palpations of a class (this project's 20 a class: split)
    prior_strength: 4.0                # variance prior, pseudo-palpations: a class towards its action's pooled
    shared_prior_strength: 16.0        #   and that pooled variance towards the actions' mean, degrees of freedom
    cv_folds: 5                        # stratified folds (leave-one-out when a class has fewer palpations)
    cv_repeats: 10
    workers: 0                         # processes generating simulated palpations; 0 = min(2, CPU count)
