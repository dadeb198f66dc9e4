# Four ROSbots crossing a room while a person walks through it (the controller does not command the walker;
# the robots sense it with its velocity and give way).  Lengths in decimetres.
#   deadlock-cbf run examples/crossing_with_walker.yaml --method adaptive --out out/walker --plot
name: crossing-with-walker
dynamics: unicycle
projection_distance: 0.5
length_unit: 0.1
robot: rosbot2-pro
steps: 600
params: {clf_mode: track}     # smooth commands for real robots (README: Robot-realistic)
agents:
  - {start: [-12, -1], goal: [12, 1], radius: 1.5}
  - {start: [12, 1], goal: [-12, -1], radius: 1.5}
  - {start: [-1, -12], goal: [1, 12], radius: 1.5}
  - {start: [1, 12], goal: [-1, -12], radius: 1.5}
movers:
  - {start: [-16, 6], radius: 2.0, path: [[16, -6]], speed: 4.0}   # 0.4 m/s
