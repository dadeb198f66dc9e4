# The screening set of session 20: instances 201-235 of nine classes with agents that wait (docs/liveness.md,
# "Measured and not landed"), 630 runs, ~8 min on 2 cores; for trying variants before the campaign,
# unseen and hold-out sets, which nothing is chosen on:
#   deadlock-cbf sweep benchmarks/screen.yaml --out out/screen --no-plots
name: screen — instances 201–235 of nine classes, for trying variants
runs:
  - scenarios:
      - {builtin: gap, agents: 3, label: gap N=3}
      - {builtin: gap, agents: 6, label: gap N=6}
      - {builtin: bent-corridor, agents: 8, label: bent corridor N=8}
      - {builtin: intersection, agents: 12, label: intersection N=12}
      - {builtin: platoons, agents: 18, label: platoons N=18}
      - {builtin: dense-crowd, agents: 20, label: dense N=20}
      - {builtin: dense-crowd, agents: 60, label: dense N=60}
      - {builtin: mixed-crowd, agents: 40, label: mixed N=40}
      - {builtin: obstacle-field, agents: 20, label: obstacle field N=20}
    methods: [adaptive, deadlock-resolution]
    presets: [roundabout]
    seeds: [201, 202, 203, 204, 205, 206, 207, 208, 209, 210, 211, 212, 213, 214, 215, 216, 217, 218, 219, 220, 221,
            222, 223, 224, 225, 226, 227, 228, 229, 230, 231, 232, 233, 234, 235]
    symmetric: false
    steps: 3000
    free_flight: false
