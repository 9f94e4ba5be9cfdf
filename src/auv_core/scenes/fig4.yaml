# Fig. 4 of Deng, Hao, Shen (JMSE 2024, 12, 1655), Section 5.1: two obstacles, at rest at first, that
# start moving: one at 0.025 m/s along x, one at (0.005, 0.01) m/s.
# RECONSTRUCTED: the paper's text lost every minus sign and gives no start, target, radii, positions,
# start-of-motion time or fixed point A. The values below are this project's choices (SPEC §9), placed so
# that both obstacles block the direct way; they are a starting point, not ground truth.
name: fig4
notes: "signs, start, target, radii, positions and moves_at reconstructed (paper gives only the speeds)"
start: [-2.5, -2.0, 0.0]
target: [2.5, 2.0, 0.0]
duration: 60.0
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
