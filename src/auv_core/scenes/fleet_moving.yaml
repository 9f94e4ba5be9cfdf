# Three vehicles crossing a field of moving obstacles (docs/FLEETS.md): two pass each other east-west,
# one goes north through both, while two obstacles drift across their ways and two stand.
name: fleet_moving
notes: "three vehicles among four obstacles, two of them moving"
duration: 60.0
vehicles:
  - {name: alpha, start: [-3.0, -0.8, 0.0], target: [3.0, 0.8, 0.0]}
  - {name: bravo, start: [3.0, -0.8, 3.1416], target: [-3.0, 0.8, 3.1416]}
  - {name: charlie, start: [0.0, -3.0, 1.5708], target: [0.0, 3.0, 1.5708]}
obstacles:
  - {id: 1, center: [-1.2, 1.6], radius: 0.3, velocity: [0.0, -0.06], moves_at: 2.0}
  - {id: 2, center: [1.4, -1.8], radius: 0.25, velocity: [-0.04, 0.05]}
  - {id: 3, center: [-1.5, -0.3], radius: 0.3}
  - {id: 4, center: [1.2, 1.2], radius: 0.25}
