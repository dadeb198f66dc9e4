"""Figures of docs/formulation.md: the three failure mechanisms of the exact formulation and the fix.

    python docs/make_figures.py        # writes docs/figures/*.png
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deadlock_cbf import Controller, preset
from deadlock_cbf.builtins import builtin
from deadlock_cbf.equations.barrier import distance_barrier
from deadlock_cbf.equations.clf import rotated_clf
from deadlock_cbf.equations.collinearity import collinearity
from deadlock_cbf.metrics import distance_to_goal
from deadlock_cbf.plotting import plot_trajectories, plt

OUT = Path(__file__).resolve().parent / "figures"


def virtual_goals(traj) -> np.ndarray:
    """ĝ = c + Qᵀ(g − c) with c = 0 (the paper's V(Qx)), (K+1, N, 2)."""
    return np.einsum("knji,nj->kni", traj.Q, traj.scenario.goals)


def mechanism_1() -> None:
    traj = _run("deadlock-resolution", "paper", 500)
    gh = virtual_goals(traj)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    plot_trajectories(traj, ax=axes[0], title="paper deadlock-resolution: paths (lines), virtual goals (dots)")
    for i in range(4):
        axes[0].plot(gh[::10, i, 0], gh[::10, i, 1], ".", ms=3, color=plt.get_cmap("tab10")(i))
    k = np.arange(traj.x.shape[0])
    axes[1].plot(k, np.linalg.norm(traj.x - gh, axis=-1).mean(axis=1), label="‖x − ĝ‖ (V_q = its square)")
    axes[1].plot(k, distance_to_goal(traj).mean(axis=1), label="‖x − g‖ (distance to the real goal)")
    axes[1].set_xlabel("time step")
    axes[1].set_ylabel("mean over agents")
    axes[1].legend()
    axes[1].set_title("mechanism 1: the virtual goal spins onto the agent")
    _save(fig, "mechanism1_spinning_goal.png")


def _task_collinearity(x: np.ndarray, goals: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """h_ij and D_ij (N, N−1) of the task CLF itself (Q = I: V_q = V), from the library's compiled equations."""
    n, d = x.shape
    h, D = np.empty((n, n - 1)), np.empty((n, n - 1))
    a, dvq, dga, grad = np.empty(d), np.empty(1), np.empty((d, 1)), np.empty(d)
    for i in range(n):
        rotated_clf(x[i], goals[i], np.eye(d), np.zeros(d), a, dvq, dga, np.empty(4 * d))
        for s, j in enumerate(j for j in range(n) if j != i):
            h[i, s] = distance_barrier(x[i], x[j], radii[i] + radii[j], grad)
            D[i, s] = collinearity(a, grad)[0]
    return h, D


def mechanism_2() -> None:
    traj = _run("clf-cbf", "paper", 300)
    sc = traj.scenario
    p = preset("paper")
    ratio, active = [], []
    for k in range(0, traj.steps, 2):
        h, D = _task_collinearity(traj.x[k], sc.goals, sc.control_radii)
        near = h < 1.0
        ratio.append(np.where(near, D, np.inf).min(axis=1) / p.epsilon)
        active.append(near.sum(axis=1))
    ratio_a, active_a = np.array(ratio), np.array(active)
    steps = np.arange(0, traj.steps, 2)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    plot_trajectories(traj, ax=axes[0], title="paper clf-cbf: stalled in a 4-agent wedge")
    axes[1].semilogy(steps, np.where(np.isfinite(ratio_a), ratio_a, np.nan)[:, 0],
                     label="min_j D_0j / ε over neighbours in contact (agent 0)")
    axes[1].plot(steps, np.maximum(active_a[:, 0], 1e-1), label="neighbours in contact (h < 1)")
    axes[1].axhline(1.0, color="k", lw=0.8, ls=":")
    axes[1].set_xlabel("time step")
    axes[1].legend()
    axes[1].set_title("mechanism 2: the wedge is not pairwise collinear (D ≫ ε)")
    _save(fig, "mechanism2_wedge.png")


def mechanism_3() -> None:
    paper = _run("adaptive", "paper", 300)
    default = _run("adaptive", "roundabout", 300)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(paper.zeta[:, 0], lw=0.8, label="paper ζ_0 (Eq. 17-18)")
    ax.plot(default.zeta[:, 0], lw=1.5, label="default ζ_0 (filtered, scale-free, gated)")
    ax.set_xlabel("time step")
    ax.set_ylabel("ζ of agent 0")
    ax.legend()
    ax.set_title("mechanism 3: ζ chatters with the last-velocity risk")
    _save(fig, "mechanism3_chatter.png")


def the_fix() -> None:
    fig, axes = plt.subplots(1, 3, figsize=(15, 5))
    for ax, m in zip(axes, ("clf-cbf", "deadlock-resolution", "adaptive")):
        plot_trajectories(_run(m, "roundabout", 500), ax=ax, title=f"default formulation, {m}")
    _save(fig, "default_paper_swap.png")


def _run(method: str, preset_name: str, steps: int):
    from deadlock_cbf.simulator import simulate

    return simulate(builtin("paper-swap"), Controller(method, preset(preset_name)), steps=steps)


def _save(fig, name: str) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(OUT / name, dpi=100)
    plt.close(fig)
    print("wrote", OUT / name)


if __name__ == "__main__":
    import argparse

    argparse.ArgumentParser(description=__doc__.splitlines()[0] + " Writes docs/figures/*.png.").parse_args()
    mechanism_1()
    mechanism_2()
    mechanism_3()
    the_fix()
