# yaml-language-server: $schema=../docs/schema/sweep.schema.json
# A sweep: success and time to goal against N, three methods, two CLF variants, ten seeded trials per case.
#   deadlock-cbf sweep examples/sweep.yaml --out out/sweep                 # process pool, every core
#   deadlock-cbf sweep examples/sweep.yaml --out out/sweep --executor dask  # a local Dask cluster (extra dask)
# Rerun the same command after a crash or Ctrl-C: finished tasks are kept and skipped.
name: circles and crowds against N
seed: 2026                      # root of the seeded trials: a task's instance depends only on what it is
runs:
  - scenarios:
      - {builtin: circle-swap, agents: [4, 6, 8, 10, 12]}
      - {builtin: dense-crowd, agents: [10, 20, 30], density: 0.1}   # a seeded class at 10 % area fraction
    methods: [adaptive, deadlock-resolution, clf-cbf]
    presets: [roundabout]
    grid: {clf_mode: [slack, track]}    # every combination of these parameter values
    trials: 10                          # seeds drawn from SeedSequence(seed) keyed on the scenario and trial
    steps: 1500                         # step budget; runs end early once everyone is home or nothing moves
