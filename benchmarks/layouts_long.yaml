# yaml-language-server: $schema=../docs/schema/sweep.schema.json
# The layouts' larger sizes (benchmarks/layouts.yaml, instances 1-5) with twice the step budget, 6 000 steps of
# 0.05 s (300 s): whether the runs not home within the evidence's 150 s are slow or held for good. Nothing was
# chosen on them. Run by
#   python benchmarks/evidence.py --sweep benchmarks/layouts_long.yaml --out docs/evidence/layouts_long
name: layouts' larger sizes with 6 000 steps (instances 1-5)
runs:
  - scenarios:
      - {builtin: t-junction, agents: 21, label: T-junction N=21}
      - {builtin: two-rooms, agents: 24, label: two rooms N=24}
      - {builtin: warehouse, agents: 40, label: warehouse N=40}
    methods: [adaptive, deadlock-resolution, orca]
    presets: [roundabout]
    seeds: [1, 2, 3, 4, 5]
    symmetric: false
    steps: 6000
    free_flight: true
