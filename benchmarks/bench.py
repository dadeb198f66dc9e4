"""Benchmark script: the same as ``deadlock-cbf bench`` (pip install 'deadlock-cbf[bench]' for the peers).

    python benchmarks/bench.py [--quick] [--json results/bench.json]
"""

from deadlock_cbf.cli import main

if __name__ == "__main__":
    import sys

    raise SystemExit(main(["bench", *sys.argv[1:]]))
