# lmpc_tracker parameters (defaults shown, SPEC §7-§8, §11). ros2 run auv_tracker lmpc_tracker --ros-args --params-file this.yaml
# Every field of TrackerNodeParams (auv_tracker/tracker_node.py), TrackerParams, IsmcGains and FalconParams is a parameter.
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
    allocation:                # thrust_cmd: constrained allocation of the wrench (auv_core.allocation)
      priority: weighted       # weighted (yaw first) | direction (the wrench scaled, its direction kept)
      error_weights: [1.0, 1.0, 100.0]  # surge, sway, yaw weights of the capacity-normalised wrench error
    wait_for_planner: false    # lock-step: wait for the planner's step note
    odom_timeout_s: 1.0        # watchdog: wall s without odometry before thrust is cut
    nominal_speed: 0.3         # m/s, for paths without timing
    max_path_poses: 1000       # plans with more poses are rejected unread
    max_stamp_age_s: 5.0       # inputs stamped more than this before the node's clock are rejected [s] (sim time)
    max_stamp_future_s: 1.0    # ... or more than this after it [s]
    single_source: true        # odom, plan, planner_step: only the first publisher is read; a second one is an ERROR
    source_timeout_s: 3.0      # a restarted node (same name) replaces a source silent this long [s]
    horizon: 10
    sample_time: 0.2
    tau_max: [1000.0, 1000.0, 500.0]
    rho: 1.0                   # relaxed contraction (SPEC §11), (0, 1]
    solver: rti-daqp           # rti-daqp | rti-qrqp | ipopt
    # issue 11 (docs/TRACKING.md): R_Δ on the wrench increments (removes the period-2 chattering at rho = 1;
    # [0.0, 0.0, 0.0] is the paper's OCP), the disturbance observer and the thrusters' first-order lag [s]
    input_rate_weights: [3.0e-06, 3.0e-06, 3.0e-05]
    disturbance_estimation: false   # true: d̂ (published as disturbance_estimate) in the model, τ_D, τ_h, contraction
    thruster_time_constant: 0.0     # s; set it to the thrusters' (0.1 in the realistic profile): an unmodelled lag destabilises the LMPC
    rti_split: false                # issue 16: true = prepare the next QP right after publishing, feedback-only step on odometry
    observer:
      time_constant: 1.0            # s, of the disturbance estimate
      bound: [300.0, 300.0, 100.0]  # N, N, N m: |d̂| never beyond
      state_gains: [0.1, 0.1, 0.2, 1.0, 1.0, 1.0]  # weight of a measurement vs the prediction (x, y, ψ, u, v, r)
      delay_steps: 0                # control steps by which odometry is late (predicted forward)
    ismc:
      boundary_layer: 0.0      # 0: exact sgn (SPEC); e.g. 0.05: tanh layer, far less thruster chatter
