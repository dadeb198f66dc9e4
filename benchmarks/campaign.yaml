# yaml-language-server: $schema=../docs/schema/sweep.schema.json
# A liveness campaign: the seeded classes of the evidence suite at the suite's own sizes, on twenty instances
# (31-50) that neither the suite (1-5), the tuning (11-14) nor the unseen sweep (21-30) run, and that no parameter
# was chosen on — success rates with four times the suite's sample, ORCA (the `orca` method, extra `peers`) beside.
# Run by: python benchmarks/evidence.py --sweep benchmarks/campaign.yaml --out docs/evidence/campaign
#             --work out/campaign-sweep --jobs 2        (1 160 runs; resumable)
name: campaign
runs:
  - &classes
    scenarios:
      - {builtin: gap, agents: 2, label: gap N=2 (head-on through a one-agent gap)}
      - {builtin: gap, agents: 3, label: gap N=3}
      - {builtin: gap, agents: 6, label: gap N=6}
      - {builtin: corridor, agents: 8, label: corridor N=8 (two-way)}
      - {builtin: bent-corridor, agents: 8, label: bent corridor N=8 (two-way)}
      - {builtin: intersection, agents: 12, label: intersection N=12}
      - {builtin: platoons, agents: 18, label: platoons N=18}
      - {builtin: dense-crowd, agents: 20, label: dense crowd N=20 (20 %)}
      - {builtin: dense-crowd, agents: 60, label: dense crowd N=60 (20 %)}
      - {builtin: dense-crowd, agents: 40, density: 0.1, label: dense crowd N=40}
      - {builtin: dense-crowd, agents: 40, density: 0.25, label: dense crowd N=40}
      - {builtin: mixed-crowd, agents: 40, label: mixed radii N=40 (15 %)}
      - {builtin: mixed-circle, agents: 8, label: circle N=8 (mixed radii)}
      - {builtin: mixed-circle, agents: 12, label: circle N=12 (mixed radii)}
      - {builtin: fence, agents: 8, label: fence N=8 (goals behind a wall)}
      - {builtin: obstacle-field, agents: 20, label: obstacle field N=20 (posts and short walls)}
    methods: [adaptive, deadlock-resolution, orca]
    presets: [roundabout]
    seeds: [31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50]
    symmetric: false
    steps: 3000
    free_flight: true
  - <<: *classes
    scenarios:
      - {builtin: crowd-3d, agents: 30, label: 3D crowd N=30 (5 %)}
      - {builtin: sphere-swap, agents: 8, label: sphere-swap N=8 (3D)}
      - {builtin: sphere-swap, agents: 20, label: sphere-swap N=20 (3D)}
    methods: [adaptive, deadlock-resolution, clf-cbf]  # no ORCA in 3D; clf-cbf: adaptive's efficiency against it
  # the one 2-D class where plain clf-cbf gets everyone home (suite: 4/5): adaptive's efficiency against it there too
  - <<: *classes
    scenarios:
      - {builtin: corridor, agents: 8, label: corridor N=8 (two-way)}
    methods: [clf-cbf]
