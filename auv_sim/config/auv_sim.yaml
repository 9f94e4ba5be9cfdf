# auv_sim parameters (defaults shown). ros2 run auv_sim auv_sim_node --ros-args --params-file this.yaml
# Every field of SimNodeParams (auv_sim/sim_node.py) and SimParams / FalconParams (auv_core) is a parameter.
# test/test_shipped_params.py checks that every value here is the declared default and every name is declared.
/**:  # any namespace (-r __ns:=/falcon)
  ros__parameters:
    # issue 12 (docs/INTEGRATION.md): managed node, frames, diagnostics
    autostart: true            # configure + activate at start-up; false: wait for a lifecycle manager
    world_frame: map           # ENU world frame id (e.g. odom)
    body_frame: base_link      # FLU body frame id
    frame_prefix: ""           # prepended to both frames (e.g. falcon/)
    frames_follow_namespace: false  # the namespace goes first (/falcon -> falcon/base_link)
    world_frame_shared: false  # the world frame is not prefixed (one map for every vehicle)
    diagnostics:
      hardware_id: ""          # "" = the namespace (falcon), else auv-mpc
      period: 1.0              # s (sim time): at most one status per period unless the level changes; 0 = every step
      naming: task             # task: "<ns>/<node>: <task>"; legacy: "/<ns>/<node>"
    command_input: wrench      # wrench (cmd_wrench) | thrusters (thrust_cmd forces, tau = B f)
    scene: fig4                # shipped scene name or path to a scene YAML
    mode: lockstep             # lockstep | realtime
    real_time_factor: 1.0      # realtime: sim s per wall s
    command_timeout_s: 10.0    # lockstep: wall s to wait for a step's wrench (step 0: startup_timeout_s), then exit with an error
    stale_command_s: 0.6       # realtime: a wrench older than this (sim s) is dropped: thrusters off
    expected_subscribers: 2    # odom subscribers (and a wrench publisher) to wait for before step 0; 0: start at once
    expected_obstacle_subscribers: 1  # obstacle subscribers (the planner) to wait for before step 0
    max_stamp_age_s: 5.0       # a wrench stamped more than this before the simulated time is rejected [s]
    max_stamp_future_s: 1.0    # ... or more than this after it [s]
    single_source: true        # cmd_wrench: only the first tracker is listened to; a second one is an ERROR
    source_timeout_s: 3.0      # a restarted node (same name) replaces a source silent this long [s]
    dt: 0.2                    # control step [s]
    substeps: 10               # RK4 substeps per control step
    thruster_saturation: false # true: pass commands through f = B+ tau clipped at +-thrust_max
    falcon:
      thrust_max: 500.0        # N per thruster
    thruster_time_constant: 0.0  # s, per-thruster first-order lag through the allocation (0: instant)
    current:                   # the ocean current (docs/WATER.md); a scene's own `current` field wins
      velocity: [0.0, 0.0]     # mean, m/s ENU
      sigma: 0.0               # Gauss-Markov speed std [m/s] (0: constant)
      direction_sigma: 0.0     # Gauss-Markov direction std [rad]
      time_constant: 60.0      # correlation time [s]
      speed_min: 0.0           # m/s
      speed_max: 5.0           # m/s
      seed: 0
    sensing:                   # what odom / obstacles carry (all zero: the true state)
      pose_sigma: [0.0, 0.0, 0.0]    # x [m], y [m], yaw [rad]; also the Odometry pose covariance
      twist_sigma: [0.0, 0.0, 0.0]   # u, v [m/s], r [rad/s]; also the twist covariance
      delay_steps: 0           # control steps between sampling and publishing
      dropout_probability: 0.0 # per step; a dropout republishes the last report
      obstacle_position_sigma: 0.0   # m, per axis
      obstacle_velocity_sigma: 0.0   # m/s, per axis
      seed: 0
    sonar:                     # issue 14 (docs/SENSING.md): a LaserScan on `sonar`, body frame
      enabled: false
      fov: 6.283185307179586   # field of view [rad] (2π: a 360° scanning sonar)
      beams: 360
      range_min: 0.1           # m
      range_max: 6.0           # m
      rate: 5.0                # scans per second of sim time (1/(rate·T) a whole number) [Hz]
      range_sigma: 0.02        # range noise [m]
      dropout_probability: 0.02      # per beam: no return (inf)
      false_return_probability: 0.002  # per beam: a return where nothing is
      seed: 0
