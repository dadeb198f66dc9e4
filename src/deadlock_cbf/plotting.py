"""Plots and animations of recorded runs.  Every function takes ``ax=`` and returns its handles; the library
never calls ``plt.show()``.  Matplotlib runs with the non-interactive Agg backend unless one is already chosen.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from .metrics import distance_to_goal  # noqa: E402
from .simulator import Trajectory  # noqa: E402

__all__ = ["agent_colors", "plot_trajectories", "plot_trajectories_3d", "plot_distance", "plot_zeta",
           "plot_snapshots", "plot_final_distance", "plot_time_to_goal", "animate", "save_run_plots"]

METHOD_COLORS = {"adaptive": "tab:blue", "deadlock-resolution": "tab:orange", "clf-cbf": "tab:green"}


def agent_colors(n: int) -> list[Any]:
    """n distinguishable colours: tab10 up to 10 agents, then evenly spaced samples of the perceptual "viridis"
    (distinct for any n, and in the same order as the agents' indices)."""
    if n <= 10:
        return [plt.get_cmap("tab10")(i) for i in range(n)]
    return [plt.get_cmap("viridis")(v) for v in np.linspace(0.0, 0.95, n)]


def _length_label(traj: Trajectory, axis: str) -> str:
    unit = traj.scenario.length_unit
    return f"{axis} [length]" if unit == 1.0 else f"{axis} [length; 1 = {unit:g} m]"


def _ax(ax: Axes | None, **kw: Any) -> Axes:
    if ax is not None:
        return ax
    _, new = plt.subplots(**kw)
    return new


def _draw_world(ax: Axes, traj: Trajectory, k: int) -> None:
    sc = traj.scenario
    colors = agent_colors(sc.n_agents)
    for c, r in zip(sc.obstacles_x, sc.obstacles_r):
        ax.add_patch(Circle((c[0], c[1]), r, color="0.35", alpha=0.8))
    for i in range(sc.n_agents):
        col = colors[i]
        ax.add_patch(Circle((traj.x[k, i, 0], traj.x[k, i, 1]), sc.control_radii[i], fill=False, color=col, lw=1.2))
        ax.plot(*sc.goals[i, :2], marker="*", ms=10, color=col, ls="none", zorder=2)
    if traj.movers_x is not None:  # uncommanded agents: their path so far (dashed) and their disc now
        for j, m in enumerate(sc.movers):
            ax.plot(traj.movers_x[: k + 1, j, 0], traj.movers_x[: k + 1, j, 1], color="0.4", ls="--", lw=1.0)
            ax.add_patch(Circle((traj.movers_x[k, j, 0], traj.movers_x[k, j, 1]), m.radius, color="0.5",
                                alpha=0.5))
    if traj.pose is not None:  # unicycles: the heading now, and every ~1/10 of the run along the path
        every = max(1, traj.steps // 10)
        idx = np.r_[np.arange(0, k, every), k]
        pose = traj.pose[idx]
        for i in range(sc.n_agents):
            ax.quiver(pose[:, i, 0], pose[:, i, 1], np.cos(pose[:, i, 2]), np.sin(pose[:, i, 2]),
                      color=colors[i], angles="xy", scale_units="xy", scale=1.0 / sc.control_radii[i],
                      width=0.004, alpha=0.8)


def plot_trajectories(traj: Trajectory, ax: Axes | None = None, upto: int | None = None,
                      title: str | None = None) -> Axes:
    """Paths of every agent up to step ``upto``, discs (controller radii) at that step, starts as dots (drawn on
    top, white-edged), goals as stars, obstacles grey, movers dashed, unicycle headings as arrows; a legend of the
    symbols.  A 3-D run gets a 3-D axes (:func:`plot_trajectories_3d`) when ``ax`` is None."""
    if traj.scenario.dim == 3 and (ax is None or getattr(ax, "name", "") == "3d"):
        return plot_trajectories_3d(traj, ax=ax, upto=upto, title=title)
    ax = _ax(ax, figsize=(5, 5))
    k = traj.steps if upto is None else upto
    colors = agent_colors(traj.scenario.n_agents)
    for i in range(traj.scenario.n_agents):
        ax.plot(traj.x[: k + 1, i, 0], traj.x[: k + 1, i, 1], color=colors[i], lw=1.5)
        ax.plot(*traj.x[0, i, :2], marker="o", ms=5, color=colors[i], mec="white", mew=0.8, zorder=4)
    _draw_world(ax, traj, k)
    _legend(ax, traj)
    ax.set_aspect("equal")
    ax.autoscale_view()
    lim = np.abs(np.concatenate([traj.x[..., :2].reshape(-1, 2), traj.scenario.goals[:, :2]])).max() + 3
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_title(title if title is not None else f"{traj.method}, t = {traj.t[k]:.2f} s")
    ax.set_xlabel(_length_label(traj, "x"))
    ax.set_ylabel(_length_label(traj, "y"))
    return ax


def _legend(ax: Axes, traj: Trajectory) -> None:
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], marker="o", ls="none", color="0.2", mec="white", label="start"),
               Line2D([], [], marker="*", ms=10, ls="none", color="0.2", label="goal"),
               Line2D([], [], marker="o", ms=9, ls="none", mfc="none", color="0.2", label="disc now")]
    if len(traj.scenario.obstacles_r):
        handles.append(Line2D([], [], marker="o", ms=9, ls="none", color="0.35", label="obstacle"))
    if traj.movers_x is not None:
        handles.append(Line2D([], [], ls="--", color="0.4", label="mover"))
    if traj.pose is not None:
        handles.append(Line2D([], [], marker=r"$\rightarrow$", ms=10, ls="none", color="0.2", label="heading"))
    ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.8)


def plot_trajectories_3d(traj: Trajectory, ax: Any = None, upto: int | None = None,
                         title: str | None = None) -> Any:
    """A 3-D run's paths in a 3-D axes: starts as dots, goals as stars, obstacles as points sized by radius."""
    if ax is None:
        fig = plt.figure(figsize=(6, 6))
        ax = fig.add_subplot(projection="3d")
    k = traj.steps if upto is None else upto
    sc = traj.scenario
    colors = agent_colors(sc.n_agents)
    for i in range(sc.n_agents):
        ax.plot(*traj.x[: k + 1, i].T, color=colors[i], lw=1.2)
        ax.scatter(*traj.x[0, i], color=colors[i], marker="o", s=18, edgecolors="white")
        ax.scatter(*sc.goals[i], color=colors[i], marker="*", s=60)
    if len(sc.obstacles_r):
        ax.scatter(*sc.obstacles_x.T, color="0.35", s=40 * sc.obstacles_r, alpha=0.6, label="obstacle")
    ax.set_xlabel(_length_label(traj, "x"))
    ax.set_ylabel(_length_label(traj, "y"))
    ax.set_zlabel(_length_label(traj, "z"))
    ax.set_title(title if title is not None else f"{traj.method}, t = {traj.t[k]:.2f} s (dots: starts, stars: goals)")
    return ax


def plot_distance(trajs: Mapping[str, Trajectory], ax: Axes | None = None, spread: bool = False) -> Axes:
    """Mean distance to goal over time [s], one line per labelled run (Fig. 1a); ``spread``: also the band from
    the nearest to the farthest agent."""
    ax = _ax(ax, figsize=(6, 4))
    for label, tr in trajs.items():
        dist = distance_to_goal(tr)
        col = METHOD_COLORS.get(tr.method)
        line = ax.plot(tr.t, dist.mean(axis=1), label=f"{label} (mean)" if spread else label, color=col)[0]
        if spread:
            ax.fill_between(tr.t, dist.min(axis=1), dist.max(axis=1), color=line.get_color(), alpha=0.2,
                            label=f"{label} (nearest to farthest agent)")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("distance to goal [length]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return ax


def plot_zeta(traj: Trajectory, ax: Axes | None = None, steps: int | None = None, window_s: float = 0.5) -> Axes:
    """Mean ζ over agents over time [s] (Fig. 1b): each step (thin) and its moving average over ``window_s``
    (thick) — an indicator that switches every step reads as its duty cycle instead of a solid block."""
    ax = _ax(ax, figsize=(6, 3))
    k = traj.steps if steps is None else min(steps, traj.steps)
    z = traj.zeta[:k].mean(axis=1)
    t = traj.t[:k]
    w = max(1, int(round(window_s / traj.scenario.dt)))
    avg = np.convolve(z, np.ones(w) / w, mode="same") if k >= w else z
    ax.plot(t, z, color="tab:blue", lw=0.4, alpha=0.5, label="mean ζ, each step")
    ax.plot(t, avg, color="tab:blue", lw=2.0, label=f"moving average over {window_s:g} s")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("mean ζ over agents")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)
    return ax


def plot_snapshots(traj: Trajectory, steps: Sequence[int], axes: Sequence[Axes] | None = None) -> list[Axes]:
    """Trajectories up to each of ``steps`` (Fig. 3)."""
    if axes is None:
        cols = 3
        rows = (len(steps) + cols - 1) // cols
        _, grid = plt.subplots(rows, cols, figsize=(4 * cols, 4 * rows))
        axes = list(np.ravel(grid))
    for ax, k in zip(axes, steps):
        plot_trajectories(traj, ax=ax, upto=min(k, traj.steps))
    return list(axes)


def plot_final_distance(table: Mapping[str, Mapping[int, tuple[float, float, float]]], ax: Axes | None = None,
                        methods: Sequence[str] | None = None) -> Axes:
    """Mean distance at the last step per N, bars from the smallest to the largest trial (Fig. 4);
    ``table[method][N] = (mean, lo, hi)``; ``methods``: which to draw (default all)."""
    return _plot_by_n(table, ax, methods, "mean distance to goal at the last step [length]",
                      "mean; bars: min–max over trials")


def plot_time_to_goal(table: Mapping[str, Mapping[int, tuple[float, float, float]]], ax: Axes | None = None,
                      methods: Sequence[str] | None = None) -> Axes:
    """The slowest agent's time to goal per N, over the trials in which every agent reached its goal:
    ``table[method][N] = (mean, lo, hi)`` in [s], NaN where no trial did (that point is not drawn)."""
    return _plot_by_n(table, ax, methods, "slowest agent's time to goal [s]",
                      "mean; bars: min–max over trials that reached every goal")


def _plot_by_n(table: Mapping[str, Mapping[int, tuple[float, float, float]]], ax: Axes | None,
               methods: Sequence[str] | None, ylabel: str, what: str) -> Axes:
    ax = _ax(ax, figsize=(6, 4))
    table = {m: r for m, r in table.items() if methods is None or m in methods}
    offsets = np.linspace(-0.2, 0.2, max(len(table), 1))
    every_n = sorted({n for rows in table.values() for n in rows})
    if every_n:
        ax.set_xlim(every_n[0] - 0.5, every_n[-1] + 0.5)
    if not any(np.isfinite(v[0]) for rows in table.values() for v in rows.values()):
        ax.text(0.5, 0.5, "nothing to draw: no trial reached every goal", transform=ax.transAxes, ha="center",
                va="center", color="0.4")
        ax.set_yticks([])
    for off, (method, rows) in zip(offsets, table.items()):
        ns = np.array(sorted(rows))
        mean, lo, hi = (np.array([rows[n][k] for n in ns], dtype=float) for k in range(3))
        if not np.isfinite(mean).any():
            ax.plot([], [], "o-", color=METHOD_COLORS.get(method), label=f"{method}: no trial reached every goal")
            continue
        ax.errorbar(ns + off, mean, yerr=[mean - lo, hi - mean], fmt="o-", capsize=3, label=method,
                    color=METHOD_COLORS.get(method))
    ax.set_xlabel("number of agents N")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize="small", title=what, title_fontsize="small", loc="best", framealpha=0.85)
    ax.grid(alpha=0.3)
    return ax


def _ffmpeg() -> bool:
    """Whether an ffmpeg is at hand: on the PATH, or the one the ``imageio-ffmpeg`` package ships (extra ``video``),
    which is then handed to matplotlib."""
    if shutil.which("ffmpeg") is not None:
        return True
    try:
        import imageio_ffmpeg
    except ImportError:
        return False
    matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return True


def animate(traj: Trajectory, path: str | Path, fps: int = 20, stride: int | None = None,
            progress: bool = False) -> Path:
    """Write an animation of ``traj``: MP4 when ``path`` ends in .mp4 and an ffmpeg is at hand (on the PATH or
    from ``pip install imageio-ffmpeg``), else a GIF beside it.  The world is drawn once and only the moving
    artists are updated each frame (blitting); ``progress``: a progress bar on stderr."""
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter

    path = Path(path)
    if path.suffix == ".mp4" and not _ffmpeg():
        path = path.with_suffix(".gif")
    stride = stride or max(1, traj.steps // 150)
    frames = list(range(0, traj.steps + 1, stride))
    fig, ax = plt.subplots(figsize=(5, 5))
    writer = FFMpegWriter(fps=fps) if path.suffix == ".mp4" else PillowWriter(fps=fps)
    if traj.scenario.dim == 3:  # 3-D axes do not blit: redraw each frame
        plt.close(fig)
        fig = plt.figure(figsize=(6, 6))
        ax3 = fig.add_subplot(projection="3d")

        def redraw(k: int) -> list[Any]:
            ax3.clear()
            plot_trajectories_3d(traj, ax=ax3, upto=k)
            return []

        anim = FuncAnimation(fig, redraw, frames=frames, blit=False)
    else:
        anim = FuncAnimation(fig, _frames(traj, ax), frames=frames, blit=True)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(frames), desc=f"animation {path.name}", unit="frame")
    anim.save(str(path), writer=writer, progress_callback=(lambda i, n: bar.update(1)) if bar else None)
    if bar is not None:
        bar.close()
    plt.close(fig)
    return path


def _frames(traj: Trajectory, ax: Axes) -> Any:
    """Draw the still world of ``traj`` into ``ax`` and return the frame function that moves the rest."""
    sc = traj.scenario
    plot_trajectories(traj, ax=ax, upto=0)  # limits, labels, legend, goals, obstacles, starts
    for art in [*ax.lines, *ax.patches, *ax.collections]:
        art.remove()
    colors = agent_colors(sc.n_agents)
    for c, r in zip(sc.obstacles_x, sc.obstacles_r):
        ax.add_patch(Circle((c[0], c[1]), r, color="0.35", alpha=0.8))
    for i in range(sc.n_agents):
        ax.plot(*sc.goals[i, :2], marker="*", ms=10, color=colors[i], ls="none", zorder=2)
        ax.plot(*traj.x[0, i, :2], marker="o", ms=5, color=colors[i], mec="white", mew=0.8, zorder=4)
    paths = [ax.plot([], [], color=colors[i], lw=1.5)[0] for i in range(sc.n_agents)]
    discs = [Circle((0.0, 0.0), sc.control_radii[i], fill=False, color=colors[i], lw=1.2) for i in range(sc.n_agents)]
    movers = [Circle((0.0, 0.0), m.radius, color="0.5", alpha=0.5) for m in sc.movers]
    for patch in (*discs, *movers):
        ax.add_patch(patch)
    heading = None
    if traj.pose is not None:
        heading = ax.quiver(traj.pose[0, :, 0], traj.pose[0, :, 1], np.cos(traj.pose[0, :, 2]),
                            np.sin(traj.pose[0, :, 2]), color=colors, angles="xy", scale_units="xy",
                            scale=1.0 / float(sc.control_radii.min()), width=0.004)
    title = ax.set_title("")

    def frame(k: int) -> list[Any]:
        for i in range(sc.n_agents):
            paths[i].set_data(traj.x[: k + 1, i, 0], traj.x[: k + 1, i, 1])
            discs[i].set_center((traj.x[k, i, 0], traj.x[k, i, 1]))
        for j, m in enumerate(movers):
            m.set_center((traj.movers_x[k, j, 0], traj.movers_x[k, j, 1]))  # type: ignore[index]  # movers ⇒ movers_x
        if heading is not None:
            p = traj.pose[k]  # type: ignore[index]
            heading.set_offsets(p[:, :2])
            heading.set_UVC(np.cos(p[:, 2]), np.sin(p[:, 2]))
        title.set_text(f"{traj.method}, t = {traj.t[k]:.2f} s")
        return [*paths, *discs, *movers, *([heading] if heading is not None else []), title]

    return frame


def save_run_plots(traj: Trajectory, out: Path) -> list[Path]:
    """The plots of ``deadlock-cbf run --plot``: trajectories (3-D axes for a 3-D run), distance to goal (mean
    and the nearest-to-farthest band), mean ζ."""
    paths = []
    for name, fn in (("trajectories.png", lambda ax: plot_trajectories(traj, ax=ax)),
                     ("distance.png", lambda ax: plot_distance({traj.method: traj}, ax=ax, spread=True)),
                     ("zeta.png", lambda ax: plot_zeta(traj, ax=ax))):
        if name == "trajectories.png" and traj.scenario.dim == 3:
            fig = plt.figure(figsize=(6, 6))
            fn(fig.add_subplot(projection="3d"))
        else:
            fig, ax = plt.subplots(figsize=(5, 5) if name == "trajectories.png" else (6, 4))
            fn(ax)
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        paths.append(out / name)
    return paths
