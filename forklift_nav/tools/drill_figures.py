"""The figures of a fault drill, from what the run recorded (no ROS: testable on made-up data).

Times are in s after the goal was sent, as the drill's `at`; the truth is `sim/true_odom`
(pose and body-frame twist of O_b from the model, stamped with the body's own time). Per fault,
over its window (its onset to the next fault's onset, or the end of the run):

- *detected after*: the first message at or after the onset with level ERROR (or STALE) on
  `controller_status` or on `/diagnostics` from the driver, the bridge or the controller,
  timed when bringup received it, from when it asked for the fault (the service call or the
  signal): a conservative figure;
- *moved after onset*: the path of O_b from the onset until it first stands (|v| < 0.01 m/s);
- *resumed after*: the first |v| > 0.05 m/s once it stood and the fault was undone;
- *max accel*: the largest |a| of O_b over 0.1 s windows of body time, from the model's
  speeds: hypot(along-track, centripetal), the change of the forward speed v_x and v_x times
  the yaw rate (also for the whole run, restarts included). `max_accel_with_slip`, the change
  of the whole velocity vector, is given too but is not that figure: the slip angle of
  Section 5.1 turns the velocity by -0.1 sgn(dtheta/dt), so each sign change of a small yaw
  rate flips its direction by 0.2 rad within a few steps, about 2 m/s^2 at 1 m/s in fault-free
  driving, a kinematic switch of the model, not a force on the load.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import itertools
import math
from typing import Any

from forklift_nav.core.geometry import wrap_angle
from forklift_nav.tools.drill import Drill, DrillFault

STAND_SPEED = 0.01     # [m/s] below it the truck stands (the figure)
MOVE_SPEED = 0.05      # [m/s] above it the drive has resumed
ACCEL_WINDOW = 0.1     # [s] of body time over which a speed change is an acceleration
_MAX_GAP = 0.3         # [s] longer windows (samples lost) would hide an acceleration


@dataclass(frozen=True)
class Sample:
    """One sim/true_odom message: received at `t`, body time `stamp` [s], pose and twist."""

    t: float
    stamp: float
    x: float
    y: float
    theta: float
    vx: float      # body frame, forward
    vy: float      # body frame, left
    wz: float

    @property
    def speed(self) -> float:
        """|v| of O_b."""
        return math.hypot(self.vx, self.vy)

    def velocity(self) -> tuple[float, float]:
        """The velocity of O_b in the map frame."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return c * self.vx - s * self.vy, s * self.vx + c * self.vy


@dataclass(frozen=True)
class Alarm:
    """A message with level ERROR or above: when it arrived, from whom, what it said."""

    t: float
    source: str
    message: str


@dataclass
class Injection:
    """What the drill did for one fault: when, and whether the node took it."""

    fault: DrillFault
    onset: float | None = None     # when it was asked for
    cleared: float | None = None   # when it was undone
    ok: bool = True
    note: str = ''


@dataclass
class Record:
    """Everything a drill run saw."""

    odom: list[Sample] = field(default_factory=list)
    alarms: list[Alarm] = field(default_factory=list)
    poses: list[float] = field(default_factory=list)                 # receive times of `pose`
    modes: list[tuple[float, str]] = field(default_factory=list)     # controller_status mode
    end: float = 0.0


@dataclass(frozen=True)
class Acceleration:
    """The largest |a| of O_b over ACCEL_WINDOW windows [m/s^2] (see the module docstring)."""

    drive: float = 0.0         # hypot(along-track, centripetal): the figure
    along_track: float = 0.0
    with_slip: float = 0.0     # the whole velocity vector, the slip angle's switches included
    at: float | None = None    # receive time of the window where `drive` peaked


def max_acceleration(samples: Sequence[Sample]) -> Acceleration:
    """The largest accelerations of O_b over ACCEL_WINDOW windows of body time."""
    ordered = sorted(samples, key=lambda s: s.stamp)
    drive = along = vector = 0.0
    when = None
    j = 0
    for i, now in enumerate(ordered):
        while j + 1 < i and now.stamp - ordered[j + 1].stamp >= ACCEL_WINDOW:
            j += 1
        before = ordered[j]
        dt = now.stamp - before.stamp
        if dt < ACCEL_WINDOW or dt > _MAX_GAP:
            continue
        (ax, ay), (bx, by) = now.velocity(), before.velocity()
        vector = max(vector, math.hypot(ax - bx, ay - by) / dt)
        tangential = (now.vx - before.vx) / dt
        centripetal = 0.5 * (now.vx * now.wz + before.vx * before.wz)
        along = max(along, abs(tangential))
        if math.hypot(tangential, centripetal) > drive:
            drive, when = math.hypot(tangential, centripetal), now.t
    return Acceleration(drive, along, vector, when)


def pose_rate(times: Sequence[float], start: float, end: float) -> float | None:
    """Poses per second that arrived in [start, end], or None with fewer than two."""
    inside = [t for t in times if start <= t <= end]
    if len(inside) < 2 or inside[-1] <= inside[0]:
        return None
    return (len(inside) - 1) / (inside[-1] - inside[0])


def fault_figures(injection: Injection, record: Record, window_end: float) -> dict[str, Any]:
    """The figures of one fault over [its onset, window_end]."""
    f = injection.fault
    onset = f.at if injection.onset is None else injection.onset
    out: dict[str, Any] = {
        'kind': f.kind, 'node': f.node or None, 'at': 'standing' if f.standing else f.at,
        'end': f.end, 'ramp': f.ramp,
        'persistent': f.persistent, 'onset': injection.onset, 'cleared': injection.cleared,
        'injected': injection.ok and injection.onset is not None, 'note': injection.note,
        'detected_after': None, 'detected_by': None, 'speed_at_onset': None,
        'moved_after_onset': None, 'stood_after': None, 'resumed_after': None,
        'reached_after_onset': any(m == 'reached' and t >= onset for t, m in record.modes),
        'max_accel': None, 'max_accel_along_track': None, 'max_accel_with_slip': None,
        # Some source already in ERROR just before: a detection figure would mean nothing.
        'alarm_before_onset': any(onset - 1.0 <= a.t < onset for a in record.alarms),
        # What the sources said while it lasted (a join or a load must raise nothing).
        'alarms_during': sorted({f'{a.source}: {a.message}' for a in record.alarms
                                 if onset <= a.t <= (injection.cleared or window_end)})}
    alarm = next((a for a in record.alarms if onset <= a.t <= window_end), None)
    if alarm is not None:
        out['detected_after'] = alarm.t - onset
        out['detected_by'] = f'{alarm.source}: {alarm.message}'
    after = [s for s in record.odom if onset <= s.t <= window_end]
    if after:
        out['speed_at_onset'] = after[0].speed
        moved, stood = 0.0, None
        for prev, s in itertools.pairwise(after):
            if prev.speed < STAND_SPEED:
                stood = prev
                break
            moved += math.hypot(s.x - prev.x, s.y - prev.y)
        else:
            stood = after[-1] if after[-1].speed < STAND_SPEED else None
        out['moved_after_onset'] = moved
        if stood is not None:
            out['stood_after'] = stood.t - onset
            undone = stood.t if f.persistent else max(stood.t, injection.cleared or math.inf)
            resumed = next((s for s in after if s.t >= undone and s.speed > MOVE_SPEED), None)
            out['resumed_after'] = None if resumed is None else resumed.t - onset
        a = max_acceleration(after)
        out.update(max_accel=a.drive, max_accel_along_track=a.along_track,
                   max_accel_with_slip=a.with_slip)
    if f.kind == 'pose_rate':
        stop = window_end if injection.cleared is None else injection.cleared
        out['rate_asked'] = f.hz
        out['rate_measured'] = pose_rate(record.poses, onset + 0.5, stop)
        out['rate_before'] = pose_rate(record.poses, onset - 2.0, onset)
    return out


def figures(drill: Drill, injections: Sequence[Injection], record: Record,
            goal: Sequence[float], final_pose: Sequence[float] | None,
            outcome: str) -> dict[str, Any]:
    """All figures of a run, as `--drill-report` writes them."""
    expected = 'stopped' if drill.persistent else 'reached'
    onsets = [i.onset if i.onset is not None else i.fault.at for i in injections]
    rows = [fault_figures(inj, record, onsets[k + 1] if k + 1 < len(onsets) else record.end)
            for k, inj in enumerate(injections)]
    a = max_acceleration(record.odom)
    out: dict[str, Any] = {
        'goal': list(goal), 'outcome': outcome, 'expected': expected,
        'as_expected': outcome == expected, 'run_time': record.end,
        'accel_window': ACCEL_WINDOW, 'max_accel': a.drive, 'max_accel_at': a.at,
        'max_accel_along_track': a.along_track, 'max_accel_with_slip': a.with_slip,
        'final_pose': None if final_pose is None else list(final_pose),
        'final_error_xy': None, 'final_error_yaw': None,
        'reached_at': next((t for t, m in record.modes if m == 'reached'), None),
        'faults': rows}
    if final_pose is not None:
        out['final_error_xy'] = math.hypot(final_pose[0] - goal[0], final_pose[1] - goal[1])
        out['final_error_yaw'] = abs(wrap_angle(goal[2] - final_pose[2]))
    return out


def _fmt(value: float | None, unit: str, digits: int = 2) -> str:
    return '-' if value is None else f'{value:.{digits}f} {unit}'


def table(figs: dict[str, Any]) -> str:
    """The figures as a text table, one row per fault, and a summary line."""
    head = ('fault', 'onset', 'detected after', 'moved after onset', 'stood after',
            'resumed after', 'max accel', 'note')
    rows = [head]
    for r in figs['faults']:
        note = r['note']
        if r['kind'] == 'pose_rate':
            note = (f'{r["rate_asked"]:g} Hz asked, {_fmt(r["rate_measured"], "Hz", 1)} '
                    f'arrived (before: {_fmt(r["rate_before"], "Hz", 1)}) {note}').strip()
        if r['alarm_before_onset']:
            note = f'ERROR before the onset {note}'.strip()
        if r['persistent']:
            note = (f'{"REACHED" if r["reached_after_onset"] else "never reached"} {note}'
                    ).strip()
        rows.append((r['kind'] + (f' {r["node"]}' if r['node'] else ''),
                     _fmt(r['onset'], 's'), _fmt(r['detected_after'], 's'),
                     _fmt(r['moved_after_onset'], 'm'), _fmt(r['stood_after'], 's'),
                     _fmt(r['resumed_after'], 's'), _fmt(r['max_accel'], 'm/s^2'), note))
    widths = [max(len(row[c]) for row in rows) for c in range(len(head))]
    lines = ['  '.join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
             for row in rows]
    lines.append(
        f'max |a| of O_b over the run {figs["max_accel"]:.2f} m/s^2 (along track and '
        f'centripetal, sim/true_odom speeds over {figs["accel_window"]:g} s windows; with the '
        f'slip switches {figs["max_accel_with_slip"]:.2f}); final error '
        f'{_fmt(figs["final_error_xy"], "m", 4)}, {_fmt(figs["final_error_yaw"], "rad", 4)}; '
        f'{figs["outcome"]} ({figs["expected"]} expected)')
    return '\n'.join(lines)
