# Fig. 6 of Deng, Hao, Shen (JMSE 2024, 12, 1655): 7 obstacles. The caption lists the initial positions
# without signs: (1,1), (0.5,0.5), (0,2), (0.5,0.5), (0.5,1), (2,1), (0.7,2) -- the duplicate proves signs
# were lost. RECONSTRUCTED: the signs below, the start, target, radii and the point A are this project's
# choices (SPEC §9); so is giving two of the obstacles a late, constant motion (Table 1's 21 solves with
# the trigger exceed the floor of ceil(163/10) = 17, so something in the scene changed). Not ground truth.
name: fig6
notes: "signs, start, target, radii and the two motions reconstructed"
start: [-2.5, -2.5, 0.7854]
target: [2.5, 2.5, 0.7854]
duration: 60.0
obstacles:
  - {id: 1, center: [-1.0, 1.0], radius: 0.3}
  - {id: 2, center: [0.5, 0.5], radius: 0.3}
  - {id: 3, center: [0.0, 2.0], radius: 0.3, velocity: [0.02, -0.02], moves_at: 6.0}
  - {id: 4, center: [-0.5, -0.5], radius: 0.3}
  - {id: 5, center: [0.5, -1.0], radius: 0.3}
  - {id: 6, center: [2.0, 1.0], radius: 0.3, velocity: [-0.02, 0.01], moves_at: 10.0}
  - {id: 7, center: [-0.7, -2.0], radius: 0.3}
