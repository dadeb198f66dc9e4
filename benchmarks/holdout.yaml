# The hold-out set: instances 51-90 of the 14 classes of the tuning set (docs/liveness.md), 1 680 runs, ~19 min on 2 cores:
#   python benchmarks/evidence.py --sweep benchmarks/holdout.yaml --out docs/evidence/holdout --work out/holdout-sweep
name: holdout — instances 51–90 of the 14 tuning classes, which nothing was chosen on (docs/liveness.md)
runs:
  - scenarios:
      - {builtin: gap, agents: 2, label: gap N=2}
      - {builtin: gap, agents: 3, label: gap N=3}
      - {builtin: gap, agents: 6, label: gap N=6}
      - {builtin: corridor, agents: 8, label: corridor N=8}
      - {builtin: bent-corridor, agents: 8, label: bent corridor N=8}
      - {builtin: intersection, agents: 12, label: intersection N=12}
      - {builtin: platoons, agents: 18, label: platoons N=18}
      - {builtin: dense-crowd, agents: 20, label: dense N=20}
      - {builtin: dense-crowd, agents: 60, label: dense N=60}
      - {builtin: mixed-crowd, agents: 40, label: mixed N=40}
      - {builtin: fence, agents: 8, label: fence N=8}
      - {builtin: obstacle-field, agents: 20, label: obstacle field N=20}
      - {builtin: crowd-3d, agents: 30, label: 3D crowd N=30}
      - {builtin: crossing, agents: 10, label: crossing N=10}
    methods: [adaptive, deadlock-resolution, clf-cbf]
    presets: [roundabout]
    seeds: [51, 52, 53, 54, 55, 56, 57, 58, 59, 60, 61, 62, 63, 64, 65, 66, 67, 68, 69, 70, 71, 72, 73, 74, 75, 76, 77, 78, 79, 80, 81, 82, 83, 84, 85, 86, 87, 88, 89, 90]
    symmetric: false
    steps: 3000
    free_flight: false
