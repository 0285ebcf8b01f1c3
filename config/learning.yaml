# ROS 2 params file for learning the palpation path from demonstrations (seed 000 §2.2–3).
# `palpation demos / train / evaluate / bench paths` read the library sections; the path_generator
# node reads its own section (ros2 run ... --ros-args --params-file config/learning.yaml).
# Units are in the names: m, s, N, Hz.

demonstrations:
  ros__parameters:
    state_every_ticks: 2               # arm state topics every 2 rig ticks of 1 ms = 500 Hz, as the graph
    start_time_s: 1700000000.0         # bag clock of a demonstration's first tick (s since the epoch)

dataset:
  ros__parameters:
    pose_topic: /follower/ee_pose          # geometry_msgs/PoseStamped, world frame
    tactile_topic: /tactile/forces         # Image 32FC3 rows × cols × [normal, shear_x, shear_y]; or /tactile/taxels
    contact_threshold: 0.007               # released preprocessing: mean normal force / its maximum
    contact_smoothing_s: 0.1               # moving average of the mean normal force before the threshold
    trim_s: 0.2                            # dropped at each end of the bag (the seed: 200 samples of 1 kHz)
    sample_period_s: 0.05                  # the seed: every 50th sample of 1 kHz = 20 Hz
    window_in: 50
    window_out: 50
    window_stride: 10                      # training windows start every 10 samples (each sample in five)
    test_share: 0.33                       # whole demonstrations held out (seed: 67 / 33)
    split_seed: 0

training:
  ros__parameters:
    layout: joint                      # joint: one x-y-z model; per_coordinate: the seed's three models
    progress: true                     # the models also read how far along the path a sample is
    hidden_units: 150
    tcn_kernel_size: 2
    tcn_dilations: [1, 2, 4, 8]
    learning_rate: 0.001               # Adam
    epochs: 15
    batch_size: 64
    input_noise_m: 0.0003              # white noise on the training inputs (per sample); without it a rollout stalls
    # An offset per window as well (the model learns to steer back onto the demonstrations' lines) is off:
    # 1 mm of it made the TCN's rolled-out lines bunch up (x DTW 0.15 m against 0.08 m, coverage of the
    # path 77 % against 95 %), as it pulls every new line back toward the training set's line positions.
    input_offset_noise_m: 0.0
    seed: 0
    threads: 1                         # torch CPU threads (the machine is shared)

path_generator:
  ros__parameters:
    model_file: models/path_tcn.pt     # relative paths are from the package root
    model_name: tcn                    # which model of the file rolls out the path
    bag: ""                            # first window from this bag; empty: from /follower/ee_pose
    phantom: silicone_block
    path_points: 0                     # 0: the length the model was trained on (mean demonstration)
