"""Shared helpers for the test suite."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True)
settings.register_profile("dev", max_examples=25, deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
VECTORS = SHARED / "vectors" / "paper_preset_2d.json"


@pytest.fixture(scope="session")
def vectors() -> dict:
    if not VECTORS.exists():
        pytest.skip(f"test vectors not found at {VECTORS}")
    return json.loads(VECTORS.read_text())


def random_world(rng: np.random.Generator, n: int, d: int, near: bool = True):
    """Non-overlapping agents (radius 2) with random goals, rotations and last velocities."""
    from deadlock_cbf.rotation import initial_rotation, integrate_rotation

    pts: list[np.ndarray] = []
    half = 7.0 if near else 30.0
    for attempt in range(100_000):
        if len(pts) == n:
            break
        if attempt and attempt % 2000 == 0:
            half *= 1.2  # crowded: widen the box rather than loop forever
        p = rng.uniform(-half, half, d)
        if all(np.linalg.norm(p - q) > 4.05 for q in pts):
            pts.append(p)
    x = np.array(pts)
    goal = rng.uniform(-12, 12, (n, d))
    k = d * (d - 1) // 2
    Q = integrate_rotation(initial_rotation(0.0, d, n), rng.uniform(-3, 3, (n, k)), 1.0)
    u_last = rng.normal(0, 3, (n, d))
    return x, goal, np.full(n, 2.0), Q, u_last
