# The "realistic" plant profile (issue 11, docs/WATER.md "The profile"): what changes between the SPEC's
# ideal plant and a Falcon-class vehicle in coastal water. Loaded by auv_core.plant_profile.load_profile;
# scripts/run_mission.py --profile realistic, scripts/soak.py --profile realistic. No profile = ideal.
name: realistic
# 0.2 m/s towards the north-west (135° ENU): for the west-to-east soak scenes it comes from 45° off the
# bow; speed σ 0.05 m/s and direction σ 0.2 rad with a 30 s correlation time, speed clipped to 0.4 m/s.
# A scene with its own `current` keeps it (fig4_current).
current:
  velocity: [-0.1414, 0.1414]
  gauss_markov: {sigma: 0.05, direction_sigma: 0.2, time_constant: 30.0, speed_min: 0.0, speed_max: 0.4}
  seed: 11
# The plant is not the controllers' model: +20 % added mass, -20 % drag (the issue's `mismatch`).
plant_model:
  added_mass: 1.2
  damping: 0.8
# Thrusters reach their command with a 0.1 s first-order lag. Per-thruster saturation stays off as in
# the ideal plant: the tracker's τ_max box is not inside the four thrusters' deliverable set (simulator.py).
thrusters:
  time_constant: 0.1
  saturation: false
# A DVL-aided INS with USBL position fixes: 5 cm position, 1° heading (0.0175 rad), 1 cm/s DVL velocity,
# 0.3°/s (0.005 rad/s) yaw rate; a fused solution at the control rate, no delay, no dropouts.
# Obstacles from a forward-looking sonar tracker: 5 cm on the centre, 2 cm/s on the velocity, per axis.
sensing:
  pose_sigma: [0.05, 0.05, 0.0175]
  twist_sigma: [0.01, 0.01, 0.005]
  delay_steps: 0
  dropout_probability: 0.0
  obstacle_position_sigma: 0.05
  obstacle_velocity_sigma: 0.02
  seed: 11
# The controllers' side (TrackerParams, docs/TRACKING.md): the tracker estimates the lumped disturbance.
# It predicts with the thrusters' lag above (Mission gives it the plant's time constant unless this
# section sets another: an unmodelled 0.1 s lag destabilises the near-deadbeat LMPC), and the planner
# adds 2σ of the odometry and obstacle noise to its hull (Mission.uncertainty_sigmas).
tracker:
  disturbance_estimation: true
