# empc_planner parameters (defaults shown, SPEC §3-§4). ros2 run auv_planner empc_planner --ros-args --params-file this.yaml
# Every field of PlannerNodeParams (auv_planner/planner_node.py) and PlannerParams (auv_core) is a parameter.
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
    # goal: [2.5, 2.0, 0.0]   # x, y, psi [m, m, rad]; unset: wait for a goal on goal_pose
    fixed_point: [0.0, 0.0]    # the trigger's fixed point A [m]
    obstacle_sync: latest      # latest (any source) | exact (the simulator, lock-step)
    obstacle_source: markers   # markers: the obstacles topic | sonar: tracks from the sonar scan (docs/SENSING.md)
    obstacle_position_sigma: 0.0  # σ of the obstacles topic's centres [m] (markers carry none): inflation + trigger dead-band
    obstacle_velocity_sigma: 0.0  # σ of its velocities [m/s]
    max_obstacle_markers: 512  # obstacle arrays with more markers are rejected unread (2 per obstacle + 1)
    max_stamp_age_s: 5.0       # inputs stamped more than this before the node's clock are rejected [s] (sim time)
    max_stamp_future_s: 1.0    # ... or more than this after it [s]
    single_source: true        # odom, obstacles: only the first publisher is read; a second one is an ERROR
    source_timeout_s: 3.0      # a restarted node (same name) replaces a source silent this long [s]
    T: 0.2
    N_p: 10
    v_max: 0.8
    r_auv: 0.1
    event_triggered: true      # false: solve every step (time-triggered comparison)
    guidance: true             # global guide beside the EMPC (docs/PLANNING.md); false: the paper's method
    guide_max_cells: 20000     # the guide's grid has at most this many cells (its cost per search)
    guide_lookahead: 3.0       # the aim: farthest visible guide point within this along the guide [m]
    guide_stall_time: 6.0      # no progress along the guide this long: re-plan it [s]
    guide_stall_replans: 2     # re-plans without progress before the planner reports stalled
    # issue 15 (docs/FLEETS.md): the other vehicles of a fleet, read-only (run_mission sets them per vehicle)
    fleet:
      vehicles: ""             # the fleet's vehicle names in scene order, comma-separated; "": no fleet
    plan_sharing:
      enabled: false           # true: predict the others along their published plans; false: constant velocity
      max_age: 2.5             # a plan older than this is stale: constant velocity [s]
      position_tolerance: 0.3  # a plan this far from the vehicle's observed position is ignored [m]
      max_fit_residual: 0.3    # a plan bending farther than this from a line is not used [m]
      max_speed: 1.0           # a plan faster than this is not trusted (1.25 v_max) [m/s]
