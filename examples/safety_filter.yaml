# Safety-filter mode: every agent follows its own nominal controller (here: proportional, capped speed), and the
# barrier rows of the default formulation only filter it.  Swap it for your own planner with
# nominal: {kind: callable, function: "my_package.my_module:my_function"}  (t, x, goals) -> u.
#   deadlock-cbf run examples/safety_filter.yaml --method clf-cbf --out out/filter --plot
name: safety-filter-swap
steps: 500
agents:
  - {start: [-10, 0], goal: [10, 0], radius: 1.0}
  - {start: [10, 0.3], goal: [-10, 0.3], radius: 1.0}
  - {start: [0, -10], goal: [0, 10], radius: 1.0}
obstacles:
  - {center: [0, 4], radius: 1.5}
nominal: {kind: proportional, gain: 1.0, speed: 3.0}
