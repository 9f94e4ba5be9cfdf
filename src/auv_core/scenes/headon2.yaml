# Two vehicles head-on along one line (docs/FLEETS.md): each must leave the line for the other. The
# 5 cm offset breaks the exact mirror symmetry a real pair never has.
name: headon2
notes: "two vehicles exchanging ends of one line"
duration: 60.0
vehicles:
  - {name: alpha, start: [-3.0, 0.0, 0.0], target: [3.0, 0.05, 0.0]}
  - {name: bravo, start: [3.0, 0.05, 3.1416], target: [-3.0, 0.0, 3.1416]}
obstacles: []
