# yaml-language-server: $schema=../docs/schema/sweep.schema.json
# The seeded classes of the evidence suite at sizes and instances the suite does not run, and that no parameter
# was chosen on (run by benchmarks/evidence.py --sweep benchmarks/unseen.yaml --out docs/evidence/unseen): how the
# defaults generalise within each class. ORCA (the `orca` method, extra `peers`) beside every case.
name: unseen
runs:
  - &sizes
    scenarios:
      - {builtin: gap, agents: 4, label: gap N=4}
      - {builtin: gap, agents: 8, label: gap N=8}
      - {builtin: corridor, agents: 12, label: corridor N=12 (two-way)}
      - {builtin: bent-corridor, agents: 6, label: bent corridor N=6 (two-way)}
      - {builtin: bent-corridor, agents: 12, label: bent corridor N=12 (two-way)}
      - {builtin: intersection, agents: 8, label: intersection N=8}
      - {builtin: intersection, agents: 16, label: intersection N=16}
      - {builtin: dense-crowd, agents: 40, label: dense crowd N=40 (20 %)}
      - {builtin: mixed-crowd, agents: 20, label: mixed radii N=20 (15 %)}
      - {builtin: obstacle-field, agents: 12, label: obstacle field N=12}
    methods: [adaptive, deadlock-resolution, clf-cbf, orca]
    presets: [roundabout]
    seeds: [21, 22, 23]
    symmetric: false
    steps: 3000
    free_flight: true
  - <<: *sizes
    scenarios:
      - {builtin: obstacle-field, agents: 20, label: obstacle field N=20 (instances 21-30)}
    seeds: [21, 22, 23, 24, 25, 26, 27, 28, 29, 30]
