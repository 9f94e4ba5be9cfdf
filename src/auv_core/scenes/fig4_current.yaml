# Fig. 4 (see fig4.yaml, same start, target and obstacles) in moving water: a 0.2 m/s current coming
# from 45° off the direct path's bow (the path runs at 38.7° ENU, the current flows towards 173.7°:
# 0.141 m/s against the vehicle, 0.141 m/s across), with Gauss–Markov variation of its speed
# (σ 0.03 m/s) and direction (σ 0.1 rad) over T_c = 30 s. Not a paper scene: this project's robustness
# scene (issue 11, docs/WATER.md). The vehicle must still plan over ground and reach the target.
name: fig4_current
notes: "fig4 (reconstructed) plus a 0.2 m/s current from 45 deg off the path's bow; not from the paper"
start: [-2.5, -2.0, 0.0]
target: [2.5, 2.0, 0.0]
duration: 60.0
current:
  velocity: [-0.1988, 0.0221]   # m/s ENU: 0.2 m/s towards 173.7° (west, a little north)
  gauss_markov: {sigma: 0.03, direction_sigma: 0.1, time_constant: 30.0, speed_max: 0.4}
  seed: 4
obstacles:
  - id: 1
    center: [-0.6, -0.5]
    radius: 0.3
    velocity: [0.025, 0.0]
    moves_at: 4.0
  - id: 2
    center: [0.8, 0.8]
    radius: 0.3
    velocity: [0.005, 0.01]
    moves_at: 4.0
