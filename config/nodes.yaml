# ROS 2 parameters of the twin's nodes (node_name: ros__parameters: ...).
# `crane-twin run` passes this file to every node, then the file given with
# --params, then its own command-line choices (case, duration, output paths).
# Standalone: `ros2 run crane_twin simulator --ros-args --params-file config/nodes.yaml`.
# The values equal the nodes' built-in defaults (checked by test/test_nodes.py).
# No node sets use_sim_time: the recorder's log times are simulation time all
# the same (log_time: clock, the /clock it records, as `ros2 bag record
# --use-sim-time` stamps), and the trajectory and comfort nodes take their
# times from the data (header stamps). Following /clock through rclpy's time
# source would wake each node 100 times a second for nothing, which costs CPU
# (docs/ros.md).
simulator:
  ros__parameters:
    case: D1-F2-d20-F
    crane_config: ""             # "" = the package's config/crane.yaml
    duration_s: 14.0             # a little past the 13 s cycle; 0 = until stopped
    accel_rate_hz: 1000          # Imu rate; divides 10 kHz; anti-aliased
    joint_rate_hz: 100           # JointState rate; divides 10 kHz
    clock_rate_hz: 100           # /clock rate; divides 10 kHz
    loads_rate_hz: 200           # /crane/loads/<joint> rate; divides 10 kHz; anti-aliased (docs/model.md)
    real_time: false
    block_steps: 0               # 0 = 200 steps (fast), 20 steps (real time)
    wait_for_setpoints: true
    setpoint_timeout_s: 30.0
    lockstep: false              # true: wait for a controller's answer to every joint state (docs/ros.md)
    lockstep_timeout_s: 10.0     # lock-step: longest wait for one answer [s of wall time]
    consumers: [recorder, comfort]
    wait_for_nodes: [""]         # e.g. [my_controller]: start once it subscribes (matched) to a stream
    flow_window_s: 0.0           # 0 = automatic: 0.2 s (fast), 1.0 s (real time)
    stall_timeout_s: 30.0
    orientation_variance: 0.0
    angular_velocity_variance: 0.0
    linear_acceleration_variance: 0.0
    lag_file: ""
    real_time_priority: 50       # real time: SCHED_FIFO of the pacing thread; its process's other threads and the consumers' receive threads 5 below (CAP_SYS_NICE); 0 = normal
    cpu_affinity: [-1]           # real time: CPUs of the simulator's process (beside a busy core, the busy one, docs/ros.md); [-1] = any, see share_busy_cpu
    share_busy_cpu: true         # real time, cpu_affinity [-1]: on the CPU a CPU-bound process takes at the start, if one does
    markers_rate_hz: 30.0        # /crane/markers [Hz of sim time]; 0 = none
    marker_scale: 0.2            # acceleration arrows [m per m/s^2]
trajectory:
  ros__parameters:
    case: D1-F2-d20-F
    crane_config: ""
    start_time_s: 0.0
comfort:
  ros__parameters:
    standard: iso2631-1
    sample_rate_hz: 1000.0
    locations: [seat_mount, seat, backrest, feet]
    topics: [""]                 # [""] = /crane/<location>/imu
    message_type: sensor_msgs/msg/Imu
    publish_rate_hz: 10.0
    block_s: 0.05                # evaluation blocks on a fixed sim-time grid (determinism)
    report_at_s: 13.0            # the paper's indices use t = 13 s
    duration_s: 0.0
    report_file: ""
    publish_weighted: true
    poll_period_s: 0.02          # queued samples taken every 20 ms of wall time
    tau_s: 1.0
    daily_exposure_h: 8.0
    consumers: [recorder]
recorder:
  ros__parameters:
    output: run.mcap
    discover: false
    end_time_s: 0.0
    linger_s: 0.3
    poll_period_s: 0.02
    case: D1-F2-d20-F
    crane_config: ""
    log_time: clock              # log times: the latest /clock recorded (simulation time)
    derive_tf: auto              # /tf + /tf_static from /crane/joint_states when tf2_msgs is missing (pip-only)
