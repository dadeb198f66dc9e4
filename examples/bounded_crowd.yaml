# Twelve agents on a ring with limited sensing and a speed bound, parameters set on top of a preset.
#   deadlock-cbf run examples/bounded_crowd.yaml --method adaptive --out out/crowd --plot
#   deadlock-cbf params --preset roundabout          # every parameter, its symbol, unit and meaning
name: bounded-crowd
steps: 900
preset: roundabout          # the default formulation; "paper" is the paper's Eq. 7/20 exactly
params:
  sensing_radius: 8.0       # [length] beyond its own disc: an agent sees neighbours within it
  u_max: 4.0                # [length/s] bound on each velocity component (rows of the QP, never a clip)
  alpha: 1.0                # CBF decay rate α [1/s]
  gamma: 1.0                # CLF decay rate γ [1/s]
agents:
  - {start: [12.0, 0.0], goal: [-12.0, 0.0], radius: 1.0}
  - {start: [10.39, 6.0], goal: [-10.39, -6.0], radius: 1.0}
  - {start: [6.0, 10.39], goal: [-6.0, -10.39], radius: 1.0}
  - {start: [0.0, 12.0], goal: [0.0, -12.0], radius: 1.0}
  - {start: [-6.0, 10.39], goal: [6.0, -10.39], radius: 1.0}
  - {start: [-10.39, 6.0], goal: [10.39, -6.0], radius: 1.0}
  - {start: [-12.0, 0.0], goal: [12.0, 0.0], radius: 1.0}
  - {start: [-10.39, -6.0], goal: [10.39, 6.0], radius: 1.0}
  - {start: [-6.0, -10.39], goal: [6.0, 10.39], radius: 1.0}
  - {start: [0.0, -12.0], goal: [0.0, 12.0], radius: 1.0}
  - {start: [6.0, -10.39], goal: [-6.0, 10.39], radius: 1.0}
  - {start: [10.39, -6.0], goal: [-10.39, 6.0], radius: 1.0}
