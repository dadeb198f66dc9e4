# yaml-language-server: $schema=../docs/schema/sweep.schema.json
# What limits the time to goal where this library is slower than ORCA: the CBF rate α (ḣ ≥ −α h, how fast an agent
# may close on a neighbour or a wall). The suite's six classes whose slowest agent takes more than 1.25× ORCA's
# time, on the suite's instances 1-5, with α = 3 (the default), 6 and 12; nothing else changes:
#   python benchmarks/evidence.py --sweep benchmarks/rate.yaml --out docs/evidence/rate --work out/rate-sweep
name: rate — the suite's classes slower than ORCA, at CBF rates α = 3, 6, 12
runs:
  - &rate
    scenarios:
      - {builtin: gap, agents: 3, label: gap N=3}
      - {builtin: intersection, agents: 12, label: intersection N=12}
      - {builtin: platoons, agents: 18, label: platoons N=18}
      - {builtin: mixed-crowd, agents: 40, label: mixed radii N=40 (15 %)}
      - {builtin: fence, agents: 8, label: fence N=8 (goals behind a wall)}
      - {builtin: obstacle-field, agents: 20, label: obstacle field N=20 (posts and short walls)}
    methods: [adaptive, deadlock-resolution]
    presets: [roundabout]
    grid: {alpha: [3.0, 6.0, 12.0]}
    seeds: [1, 2, 3, 4, 5]
    symmetric: false
    steps: 3000
    free_flight: true
  - {<<: *rate, methods: [orca], grid: {}}
