"""Figures like the paper's Figs. 6-21: the path, position and heading, v_d and delta_d over time.

`paper_figure` draws one setup per row beside the paper's numbers; `runs_figure` overlays runs;
`entry_figure` draws the pallet entries of a Monte Carlo batch.

matplotlib is imported only here, with the Agg backend, so nothing else needs a display.
"""
from __future__ import annotations

from collections.abc import Sequence
import math
from pathlib import Path
import textwrap
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use('Agg')
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
import matplotlib.pyplot as plt
import numpy as np

from forklift_nav.core.controller import Mode
from forklift_nav.sim.scenario import ScenarioResult, Trace

if TYPE_CHECKING:
    from forklift_nav.bags.replay import ReplayResult
    from forklift_nav.sim.montecarlo import BatchResult

Pose = tuple[float, float, float]
LENGTH, WIDTH = 1.3, 0.9     # drawn truck outline [m]: O_b to drive wheel, track
FORMATS = ('.png', '.svg', '.pdf')
TIME_LABEL = 't [s] from the goal'
# paper_figure: v and delta within the truck's physical range, so that a chattering law (the
# paper's truck allows 10 m/s) does not flatten the rest.
V_SHOWN = 2.0                 # [m/s], above the real truck's 1.5 m/s
DELTA_SHOWN = 1.6581          # [rad], the steering's mechanical stop (95 deg)
ZOOM = 0.5                    # [m] half-width of the zoom around the goal
ROW_HEIGHT, FIGURE_WIDTH = 3.2, 16.0   # [in]
HEADER_CHARS = 34             # a line of a row's header text
SNAPSHOT_STYLE = {'color': 'C3', 'ls': ':', 'lw': 1.2}
COLUMNS = ('', 'path of O_b\ntruck: start grey, snapshot red', f'last {ZOOM:g} m to the goal',
           'position error', 'heading error', 'drive-wheel speed v_d', 'steering angle delta_d')
COLUMN_WIDTHS = (1.6, 2.4, 2.0, 2.5, 2.5, 2.5, 2.5)
# A pale colour for each controller mode's band (driving blue, reached green, a fault red).
MODE_COLORS = {Mode.IDLE: '#eeeeee', Mode.STARTING: '#fff3b0', Mode.FORWARD: '#c6dbef',
               Mode.BACKWARD: '#9ecae1', Mode.ESCAPING: '#dadaeb', Mode.HOLDING: '#fdd0a2',
               Mode.ALIGNING: '#d4b9da', Mode.APPROACHING: '#ccebc5', Mode.ENTERING: '#b8e186',
               Mode.REPOSITIONING: '#e5f5e0', Mode.TURNING: '#fde0ef', Mode.SETTLING: '#d0f0f8',
               Mode.REACHED: '#74c476', Mode.STOPPED: '#fb6a4a'}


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


def _shade_modes(axes: Sequence[plt.Axes], trace: Trace) -> dict[str, Patch]:
    """Shade each controller mode's span behind the time panels; the legend patch per mode."""
    shown: dict[str, Patch] = {}
    for start, end, mode in mode_segments(trace.t, trace.mode):
        for ax in axes:
            ax.axvspan(start, end, color=_mode_color(mode), alpha=0.5, lw=0, zorder=0)
        shown.setdefault(mode, Patch(color=_mode_color(mode), alpha=0.5, label=mode))
    return shown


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
        shown = _shade_modes(timed, runs[0][1])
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


def _clip(ax: plt.Axes, name: str, values: Sequence[float], limit: float, unit: str) -> None:
    """Show +-limit on ax; if the signal goes beyond it, say so and how far in a note on top."""
    ax.set_ylim(-1.08 * limit, 1.08 * limit)
    peak = float(np.max(np.abs(values), initial=0.0))
    if peak > limit:
        ax.text(0.98, 0.97, f'clipped: |{name}| {peak:.3g} {unit}', transform=ax.transAxes,
                ha='right', va='top', color='C3', fontsize=6, zorder=5, in_layout=False,
                bbox={'fc': 'white', 'ec': 'C3', 'lw': 0.5, 'alpha': 0.9})


def _heading_error(t: Sequence[float], theta: Sequence[float],
                   goal: float) -> tuple[np.ndarray, np.ndarray]:
    """The heading error wrapped to [-pi, pi], broken (NaN) where it wraps, not drawn across."""
    error = np.remainder(np.asarray(theta) - goal + math.pi, 2 * math.pi) - math.pi
    wraps = np.flatnonzero(np.abs(np.diff(error)) > math.pi) + 1
    return np.insert(np.asarray(t, float), wraps, np.nan), np.insert(error, wraps, np.nan)


def _row_text(result: ScenarioResult, snapshot: float, paper: str) -> str:
    """A setup's header: its pose at the paper's snapshot beside the paper's, and how it ends."""
    def pose(p: Sequence[float]) -> str:
        return f'({p[0]:.3f}, {p[1]:.3f}, {math.remainder(p[2], 2 * math.pi):.3f})'

    def when(t: float | None) -> str:
        return 'never' if t is None else f'{t:.1f} s'

    return '\n'.join([f'at {snapshot:g} s: {pose(result.pose_at(snapshot))}',
                      textwrap.fill(f'paper: {paper}', HEADER_CHARS),
                      f'at the end: {pose(result.final_pose)}',
                      f'within tolerance from: {when(result.time_to_within_tolerance)}',
                      f'reached at: {when(result.time_to_reached)}'])


def _path_panels(ax_xy: plt.Axes, ax_zoom: plt.Axes, result: ScenarioResult,
                 snapshot: float) -> None:
    """The whole path with the truck at the start and at the snapshot; the last ZOOM m of it."""
    trace, (gx, gy, _) = result.trace, result.goal
    at = result.pose_at(snapshot)
    for ax in (ax_xy, ax_zoom):
        ax.plot([p[0] for p in trace.true_pose], [p[1] for p in trace.true_pose],
                color='C0', lw=0.9)
        ax.plot([gx], [gy], 'k*', ms=9, zorder=3)
        ax.plot([at[0]], [at[1]], 'o', color='C3', ms=4, zorder=3)
        ax.set(xlabel='x [m]', ylabel='y [m]')
        ax.grid(True, lw=0.3)
    _draw_truck(ax_xy, *trace.true_pose[0], '#969696')
    _draw_truck(ax_xy, *at, 'C3')
    ax_xy.add_patch(Rectangle((gx - ZOOM, gy - ZOOM), 2 * ZOOM, 2 * ZOOM, fill=False,
                              ls='--', lw=0.6, ec='k'))
    ax_xy.set_aspect('equal', adjustable='datalim')
    ax_zoom.plot([result.final_pose[0]], [result.final_pose[1]], 'kx', ms=6, zorder=3)
    ax_zoom.set(xlim=(gx - ZOOM, gx + ZOOM), ylim=(gy - ZOOM, gy + ZOOM))
    ax_zoom.set_aspect('equal', adjustable='box')


def _time_panels(axes: Sequence[plt.Axes], trace: Trace, goal: Pose, snapshot: float) -> None:
    """Position errors, heading error, v_d and delta_d over time; the snapshot dotted."""
    ax_pos, ax_theta, ax_v, ax_delta = axes
    x, y, theta = (np.array(a) for a in zip(*trace.true_pose, strict=True))
    ax_pos.plot(trace.t, x - goal[0], color='C0', lw=0.9)
    ax_pos.plot(trace.t, y - goal[1], color='C1', lw=0.9)
    ax_pos.set_ylabel('[m]')
    ax_theta.plot(*_heading_error(trace.t, theta, goal[2]), color='C2', lw=0.9)
    ax_theta.set(ylabel='[rad]', ylim=(-1.08 * math.pi, 1.08 * math.pi),
                 yticks=np.linspace(-math.pi, math.pi, 5),
                 yticklabels=['-pi', '-pi/2', '0', 'pi/2', 'pi'])
    for ax, name, command, limit, unit in ((ax_v, 'v_d', trace.v_d, V_SHOWN, 'm/s'),
                                           (ax_delta, 'delta_d', trace.delta_d, DELTA_SHOWN,
                                            'rad')):
        ax.plot(trace.t, command, color='k', lw=0.8)
        ax.set_ylabel(f'[{unit}]')
        _clip(ax, name, command, limit, unit)
    for ax in axes:
        ax.axvline(snapshot, **SNAPSHOT_STYLE)
        ax.grid(True, lw=0.3)


def paper_figure(runs: Sequence[tuple[str, ScenarioResult]], *, snapshot: float, paper: str,
                 title: str = '') -> Figure:
    """One row per recorded run (label, result), drawn as the paper's figures are.

    Columns: the setup's pose at the paper's `snapshot` time [s] beside the paper's numbers
    (`paper`, as text); the path with the truck at the start and at the snapshot; the last
    ZOOM m around the goal; x and y errors, the heading error, v_d and delta_d over time,
    with the controller's modes shaded. A dotted line marks the snapshot in every time panel;
    v_d and delta_d are shown within the truck's physical range, and a panel says what it
    clips. Time panels share one scale per column, so the rows compare.
    """
    if any(result.trace is None for _, result in runs):
        raise ValueError('paper_figure needs runs recorded with record=True')
    with plt.rc_context({'font.size': 7, 'axes.titlesize': 7, 'axes.labelsize': 7}):
        fig = plt.figure(figsize=(FIGURE_WIDTH, ROW_HEIGHT * len(runs) + 0.9),
                         layout='constrained')
        grid = fig.add_gridspec(len(runs), len(COLUMNS), width_ratios=COLUMN_WIDTHS)
        axes = [[fig.add_subplot(grid[row, k]) for k in range(len(COLUMNS))]
                for row in range(len(runs))]
        modes: dict[str, Patch] = {}
        for row, (label, result) in enumerate(runs):
            head, ax_xy, ax_zoom, *timed = axes[row]
            for k, ax in enumerate(timed, start=3):
                if ax is not axes[0][3]:
                    ax.sharex(axes[0][3])
                if row:
                    ax.sharey(axes[0][k])
                ax.tick_params(labelbottom=row == len(runs) - 1)
            head.axis('off')
            head.text(0.0, 1.0, label, fontweight='bold', va='top', transform=head.transAxes)
            head.text(0.0, 0.86, _row_text(result, snapshot, paper), va='top',
                      family='monospace', fontsize=6, transform=head.transAxes, in_layout=False,
                      bbox={'fc': '#f7f7f7', 'ec': '#bdbdbd', 'lw': 0.5})
            _path_panels(ax_xy, ax_zoom, result, snapshot)
            _time_panels(timed, result.trace, result.goal, snapshot)
            if result.trace.mode:
                modes |= _shade_modes(timed, result.trace)
        for ax, name in zip(axes[0], COLUMNS, strict=True):
            ax.set_title(name, loc='left')
        for ax in axes[-1][3:]:
            ax.set_xlabel('t [s]')
        lines = [Line2D([], [], color='C0', label='x - x_g'),
                 Line2D([], [], color='C1', label='y - y_g'),
                 Line2D([], [], color='C2', label='theta - theta_g, wrapped'),
                 Line2D([], [], color='k', lw=0.8, label='v_d, delta_d (commands)'),
                 Line2D([], [], **SNAPSHOT_STYLE, label=f"paper's snapshot, {snapshot:g} s"),
                 Line2D([], [], color='C3', marker='o', ls='', ms=4, label='pose then'),
                 Line2D([], [], color='k', marker='x', ls='', ms=6, label='final pose'),
                 Line2D([], [], color='k', marker='*', ls='', ms=8, label='goal')]
        fig.legend(handles=lines + list(modes.values()), loc='outside lower center',
                   ncol=len(lines) + len(modes), fontsize=6, frameon=False)
        if title:
            fig.suptitle(title, fontsize=9)
    return fig


def entry_figure(batch: BatchResult, entry_length: float, xy_tolerance: float,
                 title: str = '') -> Figure:
    """Each truck's lateral offset from the goal's axis against its distance to go, TRUE pose.

    From the first `entering` sample on (`sim.closed_loop.ClosedLoop`), with the tolerance and
    the half of it the staging leaves for the entry (`core.entry`).
    """
    fig, ax = plt.subplots(figsize=(8, 4.5))
    trucks: dict[int, tuple[list[float], list[float]]] = {}
    for at, to_go, lateral in batch.entry_trace:
        for i, d, y in zip(at.tolist(), to_go.tolist(), lateral.tolist(), strict=True):
            line = trucks.setdefault(i, ([], []))
            line[0].append(d)
            line[1].append(1e3 * y)
    for to_go_m, lateral_mm in trucks.values():
        ax.plot(to_go_m, lateral_mm, lw=0.5, color='C0', alpha=0.4)
    for level, style in ((xy_tolerance, '-'), (0.5 * xy_tolerance, ':')):
        for sign in (1.0, -1.0):
            ax.axhline(sign * 1e3 * level, color='C3', ls=style, lw=1.0)
    ax.axvline(entry_length, color='0.5', ls='--', lw=0.8)
    ax.set(xlabel='distance to go along the goal\'s axis [m] (the staging pose dashed)',
           ylabel='lateral offset [mm]', xlim=(entry_length + 0.1, -0.05),
           title=title or f'{len(trucks)} pallet entries of {entry_length:g} m: tolerance '
                          'red, the half the entry may use dotted')
    ax.grid(True, lw=0.3)
    fig.tight_layout()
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
