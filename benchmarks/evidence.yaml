# yaml-language-server: $schema=../docs/schema/sweep.schema.json
# The evidence suite of docs/formulation.md as a sweep file (deadlock-cbf sweep; run by benchmarks/evidence.py,
# which turns the sweep's rows into docs/evidence/evidence.md).
#
# Fixed scenarios run their symmetric instance and seeded trials (Scenario.perturbed: random rotation, start jitter)
# with the default formulation, its `track` CLF variant and the paper's formulation; the seeded classes
# (deadlock_cbf.classes) run five new instances each, not with the paper's formulation. ORCA (the `orca` method,
# extra `peers`) runs beside every 2-D single-integrator case; every run also times each agent alone (free flight).
name: evidence
runs:
  # circles N = 2…12: the symmetric start and ten seeded trials
  - &circles
    scenarios: [{builtin: circle-swap, agents: [2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12], label: circle}]
    methods: [adaptive, deadlock-resolution, clf-cbf, orca]
    presets: [roundabout]
    seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
    symmetric: true
    steps: 1500
    free_flight: true
  - {<<: *circles, methods: [adaptive, deadlock-resolution, clf-cbf], params: {clf_mode: track}}
  - {<<: *circles, methods: [adaptive, deadlock-resolution, clf-cbf], presets: [paper], seeds: [1, 2]}
  # large circles
  - &large
    <<: *circles
    scenarios: [{builtin: circle-swap, agents: 20, label: "circle N=20 (R=20)"}]
    seeds: [1, 2, 3]
    steps: 2000
  - {<<: *large, methods: [adaptive, deadlock-resolution, clf-cbf], params: {clf_mode: track}}
  - {<<: *large, methods: [adaptive, deadlock-resolution, clf-cbf], presets: [paper], seeds: [1, 2]}
  - &huge
    <<: *circles
    scenarios: [{builtin: circle-swap, agents: 50, label: "circle N=50 (R=50)"}]
    seeds: [1]
    steps: 3000
  - {<<: *huge, methods: [adaptive, deadlock-resolution, clf-cbf], params: {clf_mode: track}}
  - {<<: *huge, methods: [adaptive, deadlock-resolution, clf-cbf], presets: [paper]}
  # the other fixed scenarios: the symmetric start and five seeded trials
  - &fixed
    <<: *circles
    scenarios:
      - {builtin: obstacle-swap, label: "obstacle-swap, unicycles"}
      - {builtin: obstacle-swap, dynamics: single_integrator, label: "obstacle-swap, single integrators"}
      - {builtin: obstacle-swap, scale: 0.1, label: "obstacle-swap, unicycles, metres"}
      - {builtin: single-obstacle}
      - {builtin: head-on}
      - {builtin: doorway, agents: 3, label: doorway N=3}
      - {builtin: crossing, agents: 6, label: crossing N=6}
      - {builtin: crossing, agents: 10, label: crossing N=10}
      - {builtin: random-goals, agents: 8, label: random-goals N=8}
      - {builtin: far-lanes, agents: 3, label: far-lanes N=3, steps: 600}
      - {builtin: sphere-swap, agents: 6, label: sphere-swap N=6 (3D)}
      - {builtin: sphere-swap, agents: 12, label: sphere-swap N=12 (3D)}
      - {builtin: sphere-swap, agents: 8, label: sphere-swap N=8 (3D)}
      - {builtin: sphere-swap, agents: 20, label: sphere-swap N=20 (3D)}
      - {builtin: circle-swap, agents: 8, scale: 0.1, label: "circle N=8, metres (r = 0.2)"}
    seeds: [1, 2, 3, 4, 5]
  - {<<: *fixed, methods: [adaptive, deadlock-resolution, clf-cbf], params: {clf_mode: track}}
  - {<<: *fixed, methods: [adaptive, deadlock-resolution, clf-cbf], presets: [paper], seeds: [1, 2]}
  # the seeded classes: five new instances each (no symmetric one), not the paper's formulation
  - &classes
    <<: *circles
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
      - {builtin: dense-crowd, agents: 100, label: dense crowd N=100 (20 %)}
      - {builtin: dense-crowd, agents: 40, density: 0.1, label: dense crowd N=40}
      - {builtin: dense-crowd, agents: 40, density: 0.25, label: dense crowd N=40}
      - {builtin: mixed-crowd, agents: 40, label: mixed radii N=40 (15 %)}
      - {builtin: mixed-circle, agents: 8, label: circle N=8 (mixed radii)}
      - {builtin: mixed-circle, agents: 12, label: circle N=12 (mixed radii)}
      - {builtin: crowd-3d, agents: 30, label: 3D crowd N=30 (5 %)}
      - {builtin: fence, agents: 8, label: fence N=8 (goals behind a wall)}
      - {builtin: obstacle-field, agents: 20, label: obstacle field N=20 (posts and short walls)}
    seeds: [1, 2, 3, 4, 5]
    symmetric: false
    steps: 3000
  - {<<: *classes, methods: [adaptive, deadlock-resolution, clf-cbf], params: {clf_mode: track}}
  # the classes with walls once more without routing (route: none), to measure what the routes do
  - <<: *classes
    scenarios:
      - {builtin: gap, agents: 6, label: gap N=6}
      - {builtin: bent-corridor, agents: 8, label: bent corridor N=8 (two-way)}
      - {builtin: intersection, agents: 12, label: intersection N=12}
      - {builtin: fence, agents: 8, label: fence N=8 (goals behind a wall)}
      - {builtin: obstacle-field, agents: 20, label: obstacle field N=20 (posts and short walls)}
    methods: [adaptive, deadlock-resolution]
    params: {route: none}
