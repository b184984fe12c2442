"""Figures like the paper's Figs. 6-13: the path, position and heading, v_d and delta_d over time.

matplotlib is imported only here, with the Agg backend, so nothing else needs a display.
"""
from __future__ import annotations

from collections.abc import Sequence
import math
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use('Agg')
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
import matplotlib.pyplot as plt

from forklift_nav.core.controller import Mode
from forklift_nav.sim.scenario import ScenarioResult, Trace

if TYPE_CHECKING:
    from forklift_nav.bags.replay import ReplayResult

Pose = tuple[float, float, float]
LENGTH, WIDTH = 1.3, 0.9     # drawn truck outline [m]: O_b to drive wheel, track
FORMATS = ('.png', '.svg', '.pdf')
TIME_LABEL = 't [s] from the goal'
# A pale colour for each controller mode's band (driving blue, reached green, a fault red).
MODE_COLORS = {Mode.IDLE: '#eeeeee', Mode.STARTING: '#fff3b0', Mode.FORWARD: '#c6dbef',
               Mode.BACKWARD: '#9ecae1', Mode.ESCAPING: '#dadaeb', Mode.HOLDING: '#fdd0a2',
               Mode.ALIGNING: '#d4b9da', Mode.APPROACHING: '#ccebc5', Mode.TURNING: '#fde0ef',
               Mode.SETTLING: '#d0f0f8', Mode.REACHED: '#74c476', Mode.STOPPED: '#fb6a4a'}


def _draw_truck(ax: plt.Axes, x: float, y: float, theta: float, color: str) -> None:
    c, s = math.cos(theta), math.sin(theta)
    corners = [(0.3, WIDTH / 2), (0.3, -WIDTH / 2), (-LENGTH, -WIDTH / 2), (-LENGTH, WIDTH / 2),
               (0.3, WIDTH / 2)]
    ax.plot([x + c * px - s * py for px, py in corners],
            [y + s * px + c * py for px, py in corners], color=color, lw=0.8)
    ax.plot([x, x + 0.5 * c], [y, y + 0.5 * s], color=color, lw=1.5)   # forks point forward


def mode_segments(t: Sequence[float], modes: Sequence[str]) -> list[tuple[float, float, str]]:
    """The spans (from, to, mode) of a run's modes over time; each ends where the next begins."""
    spans: list[tuple[float, float, str]] = []
    for k, (tk, mode) in enumerate(zip(t, modes, strict=True)):
        end = t[k + 1] if k + 1 < len(t) else tk
        if spans and spans[-1][2] == mode:
            spans[-1] = (spans[-1][0], end, mode)
        elif mode:
            spans.append((tk, end, mode))
    return spans


def _mode_color(mode: str) -> str:
    return next((c for m, c in MODE_COLORS.items() if m.value == mode), '#bdbdbd')


def runs_figure(runs: Sequence[tuple[str, Trace, Pose]], goal: Pose, title: str = '') -> Figure:
    """Path, x and y, heading, speed and steering of recorded runs (label, trace, final pose).

    Times count from the goal. Colours tell the runs apart (named in the path's legend), line
    styles the quantities (named once per panel); with one run its controller modes are
    shaded bands behind the time panels.
    """
    fig = plt.figure(figsize=(12, 11))
    grid = fig.add_gridspec(3, 2)
    ax_xy = fig.add_subplot(grid[0:2, 0])
    ax_pos, ax_theta = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    ax_v, ax_delta = fig.add_subplot(grid[2, 0]), fig.add_subplot(grid[2, 1])
    timed = (ax_pos, ax_theta, ax_v, ax_delta)
    for ax in timed[1:]:
        ax.sharex(ax_pos)
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for (label, trace, final_pose), color in zip(runs, colors, strict=False):
        ax_xy.plot([p[0] for p in trace.true_pose], [p[1] for p in trace.true_pose],
                   color=color, label=label)
        _draw_truck(ax_xy, *trace.true_pose[0], color)
        _draw_truck(ax_xy, *final_pose, color)
        ax_pos.plot(trace.t, [p[0] for p in trace.true_pose], '-', color=color)
        ax_pos.plot(trace.t, [p[1] for p in trace.true_pose], '--', color=color)
        ax_theta.plot(trace.t, [p[2] for p in trace.true_pose], '-', color=color)
        ax_v.plot(trace.t, trace.v_d, '-', color=color)
        ax_v.plot(trace.t, trace.v, '--', color=color, lw=0.8)
        ax_delta.plot(trace.t, trace.delta_d, '-', color=color)
        ax_delta.plot(trace.t, trace.delta, '--', color=color, lw=0.8)
    style = colors[0] if len(runs) == 1 else 'k'
    for ax, names in ((ax_pos, ('x', 'y')), (ax_theta, ('theta',)),
                      (ax_v, ('v_d (command)', 'v (measured)')),
                      (ax_delta, ('delta_d (command)', 'delta (measured)'))):
        ax.legend(handles=[Line2D([], [], color=style, ls=ls, label=name)
                           for ls, name in zip(('-', '--'), names, strict=False)],
                  fontsize=7, loc='upper right')
    if len(runs) == 1 and runs[0][1].mode:
        trace = runs[0][1]
        shown: dict[str, Patch] = {}
        for start, end, mode in mode_segments(trace.t, trace.mode):
            for ax in timed:
                ax.axvspan(start, end, color=_mode_color(mode), alpha=0.5, lw=0, zorder=0)
            shown.setdefault(mode, Patch(color=_mode_color(mode), alpha=0.5, label=mode))
        fig.legend(handles=list(shown.values()), loc='lower center', ncol=len(shown),
                   fontsize=8, title='controller mode', title_fontsize=8)
    gx, gy, _ = goal
    ax_xy.plot([gx], [gy], 'k*', ms=10, label='goal')
    ax_xy.set(xlabel='x [m]', ylabel='y [m]', title='path of O_b')
    ax_xy.set_aspect('equal', adjustable='datalim')
    ax_xy.legend(fontsize=7)
    ax_pos.set(ylabel='[m]', title='position x(t), y(t)')
    ax_theta.set(ylabel='[rad]', title='heading theta(t)')
    ax_v.set(xlabel=TIME_LABEL, ylabel='[m/s]', title='drive-wheel speed')
    ax_delta.set(xlabel=TIME_LABEL, ylabel='[rad]', title='steering angle')
    for ax in (ax_xy, *timed):
        ax.grid(True, lw=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig


def save(fig: Figure, path: Path | str) -> None:
    """Write a figure as an image (PNG, SVG or PDF by the file's suffix) and close it."""
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_runs(results: Sequence[ScenarioResult], path: Path | str,
              labels: Sequence[str] | None = None, title: str = '') -> None:
    """Simulated runs recorded with `record=True`, labelled by law unless `labels` say."""
    if any(r.trace is None for r in results):
        raise ValueError('plot_runs needs runs recorded with record=True')
    labels = list(labels or [r.law for r in results])
    save(runs_figure([(label, r.trace, r.final_pose)
                      for label, r in zip(labels, results, strict=False)],
                     results[0].goal, title), path)


def plot_replay(result: ReplayResult, path: Path | str, title: str = '') -> None:
    """Draw an offline replay of a bag.

    The path, rho/alpha/phi, v_d and delta_d over time, with the recorded commands dashed.
    """
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    ax_xy, ax_nav, ax_v, ax_delta = axes.ravel()
    ax_xy.plot([p[0] for p in result.poses], [p[1] for p in result.poses], lw=1.0,
               label='pose (NAV200)')
    if result.poses:
        _draw_truck(ax_xy, *result.poses[0], 'C0')
        _draw_truck(ax_xy, *result.poses[-1], 'C0')
    for goal in result.goals:
        if goal.accepted:
            ax_xy.plot([goal.x], [goal.y], 'k*', ms=10)
    for k, name in enumerate(('rho [m]', 'alpha [rad]', 'phi [rad]')):
        ax_nav.plot(result.t, [n[k] for n in result.nav], label=name)
    # A recorded command at the time of the pose it answers (else when it was recorded).
    pose_t = dict(zip(result.stamps, result.t, strict=True))
    recorded = sorted((pose_t.get(s, result.recorded_t[s]), w * result.wheel_radius, d)
                      for s, (w, d) in result.recorded.items())
    ax_v.plot(result.t, [c[0] for c in result.commands], label='v_d (replay)')
    ax_v.plot([r[0] for r in recorded], [r[1] for r in recorded], '--', lw=0.8,
              label='v_d (recorded)')
    ax_delta.plot(result.t, [c[1] for c in result.commands], label='delta_d (replay)')
    ax_delta.plot([r[0] for r in recorded], [r[2] for r in recorded], '--', lw=0.8,
                  label='delta_d (recorded)')
    ax_xy.set(xlabel='x [m]', ylabel='y [m]', title='path of O_b')
    ax_xy.set_aspect('equal', adjustable='datalim')
    ax_nav.set(xlabel='t [s]', title='navigation variables')
    ax_v.set(xlabel='t [s]', ylabel='[m/s]', title='drive-wheel speed command')
    ax_delta.set(xlabel='t [s]', ylabel='[rad]', title='steering angle command')
    for ax in axes.ravel():
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7)
    changed = ', '.join(f'{k}={v}' for k, v in result.changed_params.items())
    fig.suptitle(title or f'replay of {Path(result.bag).name}'
                 + (f' with {changed}' if changed else ''))
    fig.tight_layout()
    save(fig, path)
