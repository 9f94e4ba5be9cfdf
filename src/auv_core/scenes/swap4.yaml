# Four vehicles exchange corners through the middle (docs/FLEETS.md): each goes to the opposite corner,
# so all four paths cross at the centre at the same time unless the vehicles give way to each other.
name: swap4
notes: "four vehicles swapping diagonal corners; no obstacles"
duration: 60.0
vehicles:
  - {name: alpha, start: [-2.5, -2.5, 0.7854], target: [2.5, 2.5, 0.7854]}
  - {name: bravo, start: [2.5, -2.5, 2.3562], target: [-2.5, 2.5, 2.3562]}
  - {name: charlie, start: [2.5, 2.5, -2.3562], target: [-2.5, -2.5, -2.3562]}
  - {name: delta, start: [-2.5, 2.5, -0.7854], target: [2.5, -2.5, -0.7854]}
obstacles: []
