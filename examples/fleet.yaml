# Four ROSbot 2 PRO robots swapping places around a post: the paper's robot experiment (Section V-C) as a fleet.
# Lengths in decimetres (length_unit 0.1 m); the wire is in metres.
#   deadlock-cbf run examples/fleet.yaml --method adaptive --out sim     # the same fleet in the simulator
#   deadlock-cbf fleet --fleet examples/fleet.yaml --out fleet-run       # fleet-sim + one process per robot
#   deadlock-cbf fleet-report fleet-run --out fleet-report --plot        # its bags as metrics and plots
name: fleet-obstacle-swap
dynamics: unicycle
projection_distance: 0.5
length_unit: 0.1
robot: rosbot2-pro
params: {clf_mode: track, margin: 0.5}
agents:
  - {name: r0, start: [-10, 0], goal: [10, 0], radius: 1.5}
  - {name: r1, start: [0, 10], goal: [0, -10], radius: 1.5}
  - {name: r2, start: [10, 0], goal: [-10, 0], radius: 1.5}
  - {name: r3, start: [0, -10], goal: [0, 10], radius: 1.5}
obstacles:
  - {center: [0, 0], radius: 2}
fleet:
  method: adaptive
  rate_hz: 20
  stale_after: 5
  forget_after: null        # never forget a silent robot (it may still be there)
  duration_s: 40
  transport: {hub: "tcp/127.0.0.1:7450", cmd_vel: Twist}
  sim: {rate_hz: 100, pose_noise: 0.0, delay_s: 0.0, loss: 0.0}
