name: reproduce-fig4
runs:
- scenarios:
  - builtin: circle-swap
    agents:
    - 4
    - 5
    - 6
    - 7
    - 8
    - 9
    - 10
    - 11
    - 12
  methods:
  - clf-cbf
  - deadlock-resolution
  - adaptive
  presets:
  - paper
  - roundabout
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  symmetric: false
  steps: 500
  stop_when_settled: false
  batch: 10
