# yaml-language-server: $schema=../docs/schema/sweep.schema.json
# The seeded classes of the evidence suite at sizes and instances the suite does not run, and that no parameter
# was chosen on (run by benchmarks/evidence.py --sweep benchmarks/unseen.yaml --out docs/evidence/unseen): how the
# defaults generalise within each class. ORCA (the `orca` method, extra `peers`) beside every 2-D case. The last two
# blocks (session 38) run the issue's classes at sizes no other file runs — gaps with 5 and 7 agents, platoons of 8
# and 32, the fence N = 4 and 12, corridors straight and bent N = 16, the intersection N = 20, dense crowds at 15 %
# and 10 %/25 % at other sizes, mixed radii N = 60, mixed-radius circles N = 6 and 16 — and in 3-D the sphere swaps
# N = 12 and 30, the crowd N = 60 and the crowd among spheres N = 40.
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
  - <<: *sizes
    scenarios:
      - {builtin: gap, agents: 5, label: gap N=5}
      - {builtin: gap, agents: 7, label: gap N=7}
      - {builtin: corridor, agents: 16, label: corridor N=16 (two-way)}
      - {builtin: bent-corridor, agents: 16, label: bent corridor N=16 (two-way)}
      - {builtin: intersection, agents: 20, label: intersection N=20}
      - {builtin: platoons, agents: 8, label: platoons N=8}
      - {builtin: platoons, agents: 32, label: platoons N=32}
      - {builtin: fence, agents: 4, label: fence N=4}
      - {builtin: fence, agents: 12, label: fence N=12}
      - {builtin: dense-crowd, agents: 30, density: 0.15, label: dense crowd N=30}
      - {builtin: dense-crowd, agents: 80, density: 0.1, label: dense crowd N=80}
      - {builtin: dense-crowd, agents: 30, density: 0.25, label: dense crowd N=30}
      - {builtin: mixed-crowd, agents: 60, label: mixed radii N=60 (15 %)}
      - {builtin: mixed-circle, agents: 6, label: circle N=6 (mixed radii)}
      - {builtin: mixed-circle, agents: 16, label: circle N=16 (mixed radii)}
  - <<: *sizes
    scenarios:
      - {builtin: sphere-swap, agents: 12, label: sphere-swap N=12 (3D)}
      - {builtin: sphere-swap, agents: 30, label: sphere-swap N=30 (3D)}
      - {builtin: crowd-3d, agents: 60, label: 3D crowd N=60 (5 %)}
      - {builtin: crowd-3d-obstacles, agents: 40, label: 3D crowd among spheres N=40}
    methods: [adaptive, deadlock-resolution, clf-cbf]  # no ORCA in 3D
