"""Figures like the paper's Figs. 6-13: path in the plane, pose over time, v_d and delta_d.

matplotlib is imported only here, with the Agg backend, so nothing else needs a display.
"""
from __future__ import annotations

from collections.abc import Sequence
import math
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt

from forklift_nav.sim.scenario import ScenarioResult

if TYPE_CHECKING:
    from forklift_nav.bags.replay import ReplayResult

LENGTH, WIDTH = 1.3, 0.9     # drawn truck outline [m]: O_b to drive wheel, track


def _draw_truck(ax: plt.Axes, x: float, y: float, theta: float, color: str) -> None:
    c, s = math.cos(theta), math.sin(theta)
    corners = [(0.3, WIDTH / 2), (0.3, -WIDTH / 2), (-LENGTH, -WIDTH / 2), (-LENGTH, WIDTH / 2),
               (0.3, WIDTH / 2)]
    ax.plot([x + c * px - s * py for px, py in corners],
            [y + s * px + c * py for px, py in corners], color=color, lw=0.8)
    ax.plot([x, x + 0.5 * c], [y, y + 0.5 * s], color=color, lw=1.5)   # forks point forward


def plot_runs(results: Sequence[ScenarioResult], path: Path | str,
              labels: Sequence[str] | None = None, title: str = '') -> None:
    """Path, pose over time and the commands of one or more recorded runs, in one PNG."""
    labels = list(labels or [r.law for r in results])
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    ax_xy, ax_pose, ax_v, ax_delta = axes.ravel()
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for result, label, color in zip(results, labels, colors, strict=False):
        trace = result.trace
        if trace is None:
            raise ValueError('plot_runs needs runs recorded with record=True')
        xs = [p[0] for p in trace.true_pose]
        ys = [p[1] for p in trace.true_pose]
        ax_xy.plot(xs, ys, color=color, label=label)
        _draw_truck(ax_xy, *trace.true_pose[0], color)
        _draw_truck(ax_xy, *result.final_pose, color)
        for k, name in enumerate(('x', 'y', 'theta')):
            style = ('-', '--', ':')[k]
            ax_pose.plot(trace.t, [p[k] for p in trace.true_pose], style, color=color,
                         label=f'{name} ({label})')
        ax_v.plot(trace.t, trace.v_d, color=color, label=f'v_d ({label})')
        ax_v.plot(trace.t, trace.v, '--', color=color, lw=0.8, label=f'v ({label})')
        ax_delta.plot(trace.t, trace.delta_d, color=color, label=f'delta_d ({label})')
        ax_delta.plot(trace.t, trace.delta, '--', color=color, lw=0.8, label=f'delta ({label})')
    gx, gy, _ = results[0].goal
    ax_xy.plot([gx], [gy], 'k*', ms=10, label='goal')
    ax_xy.set(xlabel='x [m]', ylabel='y [m]', title='path of O_b')
    ax_xy.set_aspect('equal', adjustable='datalim')
    ax_pose.set(xlabel='t [s]', ylabel='[m], [rad]', title='x(t), y(t), theta(t)')
    ax_v.set(xlabel='t [s]', ylabel='[m/s]', title='drive-wheel speed')
    ax_delta.set(xlabel='t [s]', ylabel='[rad]', title='steering angle')
    for ax in axes.ravel():
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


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
    fig.savefig(path, dpi=110)
    plt.close(fig)
