# Six drones swapping through the centre of a sphere in 3-D, past a spherical obstacle (single integrators).
#   deadlock-cbf run examples/swap_3d.yaml --method adaptive --out out/3d --plot     # trajectories.png in 3-D
name: swap-3d
steps: 600
agents:
  - {start: [10, 0, 0], goal: [-10, 0, 0], radius: 1.5}
  - {start: [-10, 0, 0], goal: [10, 0, 0], radius: 1.5}
  - {start: [0, 10, 0], goal: [0, -10, 0], radius: 1.5}
  - {start: [0, -10, 0], goal: [0, 10, 0], radius: 1.5}
  - {start: [0, 0, 10], goal: [0, 0, -10], radius: 1.5}
  - {start: [0, 0, -10], goal: [0, 0, 10], radius: 1.5}
obstacles:
  - {center: [3, 3, 3], radius: 1.5}
