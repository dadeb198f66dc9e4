# yaml-language-server: $schema=../docs/schema/sweep.schema.json
# The 14 tuning classes on the hold-out's first five instances (51-55) at other scales (lengths x 0.1 and x 10:
# sensing radius and speed bound scale with them) and, in 2-D, as unicycles (the near-identity diffeomorphism,
# projection distance 0.05) — run by
#   python benchmarks/evidence.py --sweep benchmarks/generalization.yaml --out docs/evidence/generalization
# and compared with the hold-out, instance by instance:
#   python benchmarks/compare.py docs/evidence/holdout/evidence.json docs/evidence/generalization/evidence.json --suffix ' · unicycles'
# Nothing was chosen on these runs.
name: generalization — the tuning classes at other scales and as unicycles (instances 51-55)
runs:
  - &base
    scenarios:
      - {builtin: gap, agents: 2, scale: 0.1, label: "gap N=2 · scale 0.1"}
      - {builtin: gap, agents: 3, scale: 0.1, label: "gap N=3 · scale 0.1"}
      - {builtin: gap, agents: 6, scale: 0.1, label: "gap N=6 · scale 0.1"}
      - {builtin: corridor, agents: 8, scale: 0.1, label: "corridor N=8 · scale 0.1"}
      - {builtin: bent-corridor, agents: 8, scale: 0.1, label: "bent corridor N=8 · scale 0.1"}
      - {builtin: intersection, agents: 12, scale: 0.1, label: "intersection N=12 · scale 0.1"}
      - {builtin: platoons, agents: 18, scale: 0.1, label: "platoons N=18 · scale 0.1"}
      - {builtin: dense-crowd, agents: 20, scale: 0.1, label: "dense N=20 · scale 0.1"}
      - {builtin: dense-crowd, agents: 60, scale: 0.1, label: "dense N=60 · scale 0.1"}
      - {builtin: mixed-crowd, agents: 40, scale: 0.1, label: "mixed N=40 · scale 0.1"}
      - {builtin: fence, agents: 8, scale: 0.1, label: "fence N=8 · scale 0.1"}
      - {builtin: obstacle-field, agents: 20, scale: 0.1, label: "obstacle field N=20 · scale 0.1"}
      - {builtin: crowd-3d, agents: 30, scale: 0.1, label: "3D crowd N=30 · scale 0.1"}
      - {builtin: crossing, agents: 10, scale: 0.1, label: "crossing N=10 · scale 0.1"}
    methods: [adaptive, deadlock-resolution]
    presets: [roundabout]
    seeds: [51, 52, 53, 54, 55]
    symmetric: false
    steps: 3000
    free_flight: false
  - <<: *base
    scenarios:
      - {builtin: gap, agents: 2, scale: 10, label: "gap N=2 · scale 10"}
      - {builtin: gap, agents: 3, scale: 10, label: "gap N=3 · scale 10"}
      - {builtin: gap, agents: 6, scale: 10, label: "gap N=6 · scale 10"}
      - {builtin: corridor, agents: 8, scale: 10, label: "corridor N=8 · scale 10"}
      - {builtin: bent-corridor, agents: 8, scale: 10, label: "bent corridor N=8 · scale 10"}
      - {builtin: intersection, agents: 12, scale: 10, label: "intersection N=12 · scale 10"}
      - {builtin: platoons, agents: 18, scale: 10, label: "platoons N=18 · scale 10"}
      - {builtin: dense-crowd, agents: 20, scale: 10, label: "dense N=20 · scale 10"}
      - {builtin: dense-crowd, agents: 60, scale: 10, label: "dense N=60 · scale 10"}
      - {builtin: mixed-crowd, agents: 40, scale: 10, label: "mixed N=40 · scale 10"}
      - {builtin: fence, agents: 8, scale: 10, label: "fence N=8 · scale 10"}
      - {builtin: obstacle-field, agents: 20, scale: 10, label: "obstacle field N=20 · scale 10"}
      - {builtin: crowd-3d, agents: 30, scale: 10, label: "3D crowd N=30 · scale 10"}
      - {builtin: crossing, agents: 10, scale: 10, label: "crossing N=10 · scale 10"}
  - <<: *base
    scenarios:
      - {builtin: gap, agents: 2, dynamics: unicycle, label: "gap N=2 · unicycles"}
      - {builtin: gap, agents: 3, dynamics: unicycle, label: "gap N=3 · unicycles"}
      - {builtin: gap, agents: 6, dynamics: unicycle, label: "gap N=6 · unicycles"}
      - {builtin: corridor, agents: 8, dynamics: unicycle, label: "corridor N=8 · unicycles"}
      - {builtin: bent-corridor, agents: 8, dynamics: unicycle, label: "bent corridor N=8 · unicycles"}
      - {builtin: intersection, agents: 12, dynamics: unicycle, label: "intersection N=12 · unicycles"}
      - {builtin: platoons, agents: 18, dynamics: unicycle, label: "platoons N=18 · unicycles"}
      - {builtin: dense-crowd, agents: 20, dynamics: unicycle, label: "dense N=20 · unicycles"}
      - {builtin: dense-crowd, agents: 60, dynamics: unicycle, label: "dense N=60 · unicycles"}
      - {builtin: mixed-crowd, agents: 40, dynamics: unicycle, label: "mixed N=40 · unicycles"}
      - {builtin: fence, agents: 8, dynamics: unicycle, label: "fence N=8 · unicycles"}
      - {builtin: obstacle-field, agents: 20, dynamics: unicycle, label: "obstacle field N=20 · unicycles"}
      - {builtin: crossing, agents: 10, dynamics: unicycle, label: "crossing N=10 · unicycles"}
