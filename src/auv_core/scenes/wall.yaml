# A wall with a way round (issue 13): eleven overlapping circles (r = 0.25 m, 0.4 m apart) across the
# straight line from start to target, from y = -1.2 m to y = 2.8 m; the way round passes south of it.
# Not a paper scene: the SPEC's planner alone (2 s horizon, pulled straight at the target) parks in
# front of it; with the global guide (PlannerParams.guidance) it goes round. Static, so the
# independent check (hard_scenes.way_exists) and every run see the same picture.
name: wall
notes: "issue 13: a wall of overlapping circles across the straight line, a way round to the south"
start: [-3.0, 0.0, 0.0]
target: [3.0, 0.0, 0.0]
duration: 60.0
obstacles:
  - id: 1
    center: [0.0, -1.2]
    radius: 0.25
  - id: 2
    center: [0.0, -0.8]
    radius: 0.25
  - id: 3
    center: [0.0, -0.4]
    radius: 0.25
  - id: 4
    center: [0.0, 0.0]
    radius: 0.25
  - id: 5
    center: [0.0, 0.4]
    radius: 0.25
  - id: 6
    center: [0.0, 0.8]
    radius: 0.25
  - id: 7
    center: [0.0, 1.2]
    radius: 0.25
  - id: 8
    center: [0.0, 1.6]
    radius: 0.25
  - id: 9
    center: [0.0, 2.0]
    radius: 0.25
  - id: 10
    center: [0.0, 2.4]
    radius: 0.25
  - id: 11
    center: [0.0, 2.8]
    radius: 0.25
