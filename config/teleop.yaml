# ROS 2 params file for the teleoperation graph (ros2 run ... --ros-args --params-file config/teleop.yaml).
# The in-process lockstep rig (`palpation sim`, tests, dataset generation) reads this same file, so a
# value here means the same thing in both. Units are in the names: m, s, N, N·m, rad, Hz.
/**:
  ros__parameters:
    phantom: silicone_block            # a file name in config/phantoms/ (without .yaml)
    # The observer streams (pad poses, contact wrench) for the recorder, the viewer and the screen, at
    # /tf's rate; the joint states stay at 500 Hz for the loops (docs/topics.md). Must divide 500 Hz.
    observer_rate_hz: 125.0
    finger_opening_m: 0.0              # fingers locked closed; the pad is on the left fingertip
    tool_parent_frame: panda_leftfinger
    tool_offset_xyz_m: [0.0, 0.0076, 0.0585]
    # Both arms start here: the pad 4 cm above the centre of the phantom, pointing down.
    ready_joint_positions_rad: [0.0072, 0.3409, 0.0072, -2.3909, -0.006, 2.7318, 0.8049]
    # The tactile pad (shared by the follower's contact model and the tactile sensor).
    rows: 4
    cols: 6
    taxel_pitch_m: 0.0047                # Xela uSkin spacing
    samples_per_taxel: 3                 # contact-patch samples per taxel pitch
    # The operator's hand as an impedance on the leader's pad (the demonstrator's and the keyboard operator's).
    hand_stiffness_n_per_m: 400.0
    hand_damping_ns_per_m: 40.0
    hand_rotational_stiffness_nm_per_rad: 4.0
    hand_rotational_damping_nms_per_rad: 0.3

leader_arm:
  ros__parameters:
    # The haptic loop (leader, wall, demonstrator, follower) and the skin are served before the
    # recorder, which buffers 2 s per topic, on a busy machine. Needs root or CAP_SYS_NICE; without: a warning.
    loop_nice: -10
    # loop_realtime_priority (SCHED_FIFO) stays 0 on a 2-core machine: with the two arms at 50 the wall,
    # the demonstrator and the recorder starved (leader unstable in one test run, bag 90 %); see docs/performance.md.
    # After a stall the leader runs at most 50 ms of its backlog: back-to-back ticks push the arm with
    # the hand's and the wall's last wrenches held while it moves (each computed for the pose it had),
    # an open-loop push that threw the pad 75 mm in 50 ms after a 337 ms stall (catch-up 250; the
    # displacement grows with the square of the backlog, so ~2 mm for 50 ms). Beyond that it pauses, as
    # the hand would (counted as skipped, lowering its real-time factor); the follower, which tracks a
    # position, catches up 250 ticks.
    max_catch_up_ticks: 50
    # Light joint damping so the leader feels massless but does not drift (N·m·s/rad).
    joint_damping_nms_per_rad: [1.0, 1.0, 1.0, 1.0, 0.3, 0.3, 0.1]

follower_arm:
  ros__parameters:
    loop_nice: -10
    # Eq. 1 gains: 1.5 × the stiffnesses of Franka's joint impedance example (600 … 50), damping × √1.5.
    # In contact the phantom's reaction deflects the pad by J K⁻¹ Jᵀ F; with Franka's gains that kept the
    # lockstep rig's pad 2.35 mm RMS off the leader's (2.7 mm in contact), too close to the 3 mm target
    # once DDS jitter adds to it; these give 1.87 mm (2.16 mm in contact). The authors' released script
    # used a fifteenth of these, which lets the phantom push the pad centimetres off the leader's path.
    kp_nm_per_rad: [900.0, 900.0, 900.0, 900.0, 375.0, 225.0, 75.0]
    kd_nms_per_rad: [36.7, 36.7, 36.7, 36.7, 12.2, 12.2, 6.1]
    leader_timeout_s: 0.05             # older leader state -> hold the joints where they are
    rejoin_after_s: 0.2                # a hold this long (a lost link, not a stalled process) ends in a rejoin:
    rejoin_s: 1.0                      # the gap to the leader closes over >= 1 s (minimum jerk)
    rejoin_speed_rad_per_s: 0.2        # ... and slower if the gap needs it (peak joint speed)
    # teleop's force guard, replay's values: above the ceiling the pad backs off straight up; above the
    # limit the follower stops following, retreats and holds until the leader's pad has been lifted
    # reengage_height_m above where it was at the abort; it then rejoins the leader (rejoin_s)
    force_ceiling_n: 8.0
    force_compliance_m_per_n: 0.0003
    force_time_constant_s: 0.02
    force_limit_n: 15.0
    retreat_height_m: 0.03
    retreat_s: 1.0
    reengage_height_m: 0.01
    mode: teleop                       # teleop | replay (execute /path/generated); settable at run time
    # replay mode (palpation_ros/control/path_tracking.py): a timed path, tracked in Cartesian space
    replay_path_period_s: 0.05         # pose spacing without pose stamps: the seed's 20 Hz
    replay_max_path_age_s: 10.0        # a (latched) path stamped longer ago is an old plan: not executed
    replay_approach_speed_m_per_s: 0.03
    replay_force_ceiling_n: 8.0        # above the demonstrations' 2.5–5 N: backs off rather than press deeper
    replay_force_compliance_m_per_n: 0.0003
    replay_force_time_constant_s: 0.02
    replay_force_limit_n: 15.0         # abort, retreat, hold
    # Surface following (the replay scenario turns it on for the learned path; exploration's palpations
    # set their own depths): the pad presses along the phantom's local normal, and the poses below the
    # surface are regulated toward the demonstrations' contact force (the hand presses 2.5–5 N; the
    # follower's contact force in two block demonstrations, seeds 100–101: median 3.8 N, 10–90 % 3.1–4.6 N),
    # within ±8 mm of the path's depth.
    replay_follow_surface: false
    replay_force_target_n: 3.5
    replay_force_gain_m_per_n_s: 0.005 # 1 N short: 5 mm/s deeper (≈0.2 s to settle on the block, 0.5 s on 35 kPa gel)
    replay_force_max_offset_m: 0.008
    replay_force_relax_s: 0.3          # off the surface the depth offset returns to the path's
    replay_retreat_height_m: 0.03
    replay_retreat_s: 1.0
    # Operational-space PD through the pad Jacobian: the exploration rig's gains (config/exploration.yaml)
    replay_stiffness_n_per_m: 3000.0
    replay_damping_ns_per_m: 90.0
    replay_rotational_stiffness_nm_per_rad: 60.0
    replay_rotational_damping_nms_per_rad: 2.0
    replay_nullspace_stiffness_nm_per_rad: 5.0
    replay_nullspace_damping_nms_per_rad: 1.0

wall_model:
  ros__parameters:
    loop_nice: -10
    # Eq. 4. k1 and k2 are stiffer than the released script's 30 N/m and 300 N so that a 10 N push
    # stops within delta_z + 3 mm of the surface (k2·(e^Δ−1) ≈ k2·Δ for Δ in metres).
    k1_n_per_m: 200.0
    k2_n: 5000.0
    delta_z_m: 0.003                   # released script: 5 mm; see docs/simulation.md
    rotation_gains_nm_per_rad: [3.0, 3.0, 0.1]   # released script: 0.01·[300, 300, 10]
    max_orientation_error_rad: 0.5236            # errors above 30° are ignored, as released
    activation_distance_m: 0.02
    neighbours: 1000                             # z_ref = mean z of this many nearest cloud points
    zref_refresh_m: 0.001                        # re-query the neighbours after moving this far

tactile_sensor:
  ros__parameters:
    loop_nice: -10                     # the skin is what the explore and replay scenarios measure with
    rate_hz: 100.0
    receptive_field_sigma_m: 0.0035              # bell-shaped, overlapping neighbours
    normal_noise_n: 0.004
    shear_noise_n: 0.002
    gain_spread: 0.03                            # per-taxel gain error (standard deviation)

demonstrator:
  ros__parameters:
    loop_nice: -10
    program: palpation                 # palpation | free_space
    seed: 0
    press_force_n: [2.5, 5.0]          # range drawn per stroke
    contact_speed_m_per_s: [0.010, 0.013]
    return_speed_m_per_s: [0.05, 0.07]
    # The pad (18.8 × 28.2 mm) kept 1–4 mm inside the phantom's edges, lines at most 17 mm apart plus
    # one at the +x edge: the strokes cover the whole top face (the examination's coverage).
    stroke_margin_m: [0.001, 0.004]    # distance kept from the phantom's edges, drawn per stroke
    stroke_spacing_m: [0.013, 0.017]   # shift along x between strokes (< the pad's 18.8 mm)
    lift_height_m: [0.015, 0.03]

# A person at the terminal instead of the demonstrator: palpation launch teleop --operator keyboard
# (palpation_ros/teleoperators/keyboard.py). A tap moves the hand target one step, a held key moves it
# at the speed; c switches coarse / fine.
keyboard_operator:
  ros__parameters:
    loop_nice: -10                     # it answers the leader's states, as the demonstrator does
    screen_rate_hz: 15.0                # the issue asks for at least 10; 15 leaves a margin on a busy machine
    coarse_step_m: 0.005
    fine_step_m: 0.001
    coarse_speed_m_per_s: 0.02
    fine_speed_m_per_s: 0.004
    key_repeat_s: 0.12                 # the same key again within this: its auto-repeat (a held key)
    press_force_n: 3.0                 # the demonstrations press 2.5-5 N
    press_force_step_n: 0.5
    press_force_max_n: 8.0             # the follower's replay_force_ceiling_n
    press_timeout_s: 1.0               # no key for this long while pressing: the press is released
    # The hand target stays in this box (phantom frame): the footprint plus the margin, from below
    # the top surface to above it; a move that would leave it is refused.
    workspace_margin_m: 0.01
    workspace_below_surface_m: 0.005
    workspace_above_surface_m: 0.06

# The recorder (nodes/recorder.py). It takes its messages at take_rate_hz, at its own pace: a recorder
# that falls behind loses the oldest of a reader queue. At nice 0 beside other busy processes (a test
# run, a browser) on this 2-core machine it fell seconds behind and its bag held 58-84 % of the 500 Hz
# streams; at -5 it is served before them and after the haptic loops (-10).
recorder:
  ros__parameters:
    loop_nice: -5
    queue_depth: 5000                  # each topic's reader queue: 10 s of a 500 Hz stream
