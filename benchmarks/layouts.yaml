# yaml-language-server: $schema=../docs/schema/sweep.schema.json
# The seeded layouts (deadlock_cbf.layouts: a T-junction, two rooms joined by two doors, warehouse aisles, a swap
# round a central post, a 3D crowd among spheres), written after every parameter was fixed: no parameter was
# chosen on them, and these runs were made once, as they stand — run by
#   python benchmarks/evidence.py --sweep benchmarks/layouts.yaml --out docs/evidence/layouts
# ORCA (the `orca` method, extra `peers`) beside every 2-D single-integrator case; the 2-D layouts also as
# unicycles (instances 1-5).
name: layouts — classes held out from all tuning (instances 1-10; a second size and unicycles on 1-5)
runs:
  - &base
    scenarios:
      - {builtin: t-junction, agents: 12, label: T-junction N=12}
      - {builtin: two-rooms, agents: 12, label: two rooms N=12}
      - {builtin: warehouse, agents: 20, label: warehouse N=20}
      - {builtin: post-swap, agents: 12, label: post swap N=12}
      - {builtin: crowd-3d-obstacles, agents: 20, label: 3D crowd among spheres N=20}
    methods: [adaptive, deadlock-resolution, clf-cbf, orca]
    presets: [roundabout]
    seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
    symmetric: false
    steps: 3000
    free_flight: true
  - <<: *base
    scenarios:
      - {builtin: t-junction, agents: 21, label: T-junction N=21}
      - {builtin: two-rooms, agents: 24, label: two rooms N=24}
      - {builtin: warehouse, agents: 40, label: warehouse N=40}
      - {builtin: post-swap, agents: 24, label: post swap N=24}
      - {builtin: crowd-3d-obstacles, agents: 40, label: 3D crowd among spheres N=40}
    seeds: [1, 2, 3, 4, 5]
  - <<: *base
    scenarios:
      - {builtin: t-junction, agents: 12, dynamics: unicycle, label: T-junction N=12 · unicycles}
      - {builtin: two-rooms, agents: 12, dynamics: unicycle, label: two rooms N=12 · unicycles}
      - {builtin: warehouse, agents: 20, dynamics: unicycle, label: warehouse N=20 · unicycles}
      - {builtin: post-swap, agents: 12, dynamics: unicycle, label: post swap N=12 · unicycles}
    methods: [adaptive, deadlock-resolution]
    seeds: [1, 2, 3, 4, 5]
