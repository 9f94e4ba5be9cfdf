# Fig. 7 of Deng, Hao, Shen (JMSE 2024, 12, 1655): 10 obstacles. The caption lists the initial positions
# without signs: (0.6,0.4), (0.7,0.25), (0.8,2), (0.5,2), (0.1,1), (2,1), (0.5,0.5), (0,1.5), (1.5,0.5),
# (1,0.5). RECONSTRUCTED: the signs below (chosen so no two obstacles overlap), the start, target, radii,
# the point A and the motion of three obstacles (one of which changes velocity) are this project's choices
# (SPEC §9); the 10-obstacle scene with moving obstacles is also the planner benchmark. Not ground truth.
name: fig7
notes: "signs, start, target, radii and the three motions reconstructed"
start: [-2.5, -2.5, 0.7854]
target: [2.5, 2.5, 0.7854]
duration: 60.0
obstacles:
  - {id: 1, center: [-0.6, 0.4], radius: 0.25}
  - {id: 2, center: [0.7, -0.25], radius: 0.25}
  - {id: 3, center: [0.8, 2.0], radius: 0.25, velocity: [-0.03, 0.0], moves_at: 3.0}
  - {id: 4, center: [-0.5, -2.0], radius: 0.25}
  - {id: 5, center: [-0.1, -1.0], radius: 0.25, velocity: [0.0, 0.02], moves_at: 5.0,
     changes: [{at: 15.0, velocity: [0.02, 0.0]}]}
  - {id: 6, center: [2.0, -1.0], radius: 0.25}
  - {id: 7, center: [0.5, 0.5], radius: 0.25}
  - {id: 8, center: [0.0, 1.5], radius: 0.25}
  - {id: 9, center: [1.5, 0.5], radius: 0.25, velocity: [0.0, 0.025], moves_at: 8.0}
  - {id: 10, center: [-1.0, -0.5], radius: 0.25}
