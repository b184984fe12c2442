"""The NAV200 driver's `/diagnostics` statuses from a `SessionSnapshot`: pure functions, no ROS.

`health_reports` gives the tasks of docs/nav200_driver.md ("Diagnostics"): 'serial link',
'pose rate', 'position quality' and, with the speed input, 'speed input'. The node
`forklift_nav.nodes.nav200_driver` publishes them through `forklift_nav.ros.diagnostics`.
"""
from __future__ import annotations

from forklift_nav.core.health import ERROR, HealthReport, OK, WARN
from forklift_nav.nav200.driver_config import DriverConfig
from forklift_nav.nav200.session import Nav200Session
from forklift_nav.nav200.session_snapshot import SessionSnapshot

# The link status turns from WARN to ERROR after this many failed requests in a row.
FAILURES_FOR_ERROR = 3

# 'pose rate' accepts +-10 % around the target, as diagnostic_updater's FrequencyStatus.
RATE_TOLERANCE = 0.1

# diagnostic_updater writes an age that cannot be given (nothing received yet) as -1.
NO_AGE = -1.0


def health_reports(snapshot: SessionSnapshot, config: DriverConfig, *, port: str,
                   baudrate: int, parity: str) -> list[HealthReport]:
    """The driver's statuses; `port` is also their `hardware_id`."""
    reports = [_link_report(snapshot, port, baudrate, parity),
               _rate_report(snapshot, snapshot.expected_rate, config.rate, port),
               _quality_report(snapshot, config.min_quality, port)]
    if config.use_speed_input:
        reports.append(_speed_report(snapshot, config, port))
    return reports


def _link_report(s: SessionSnapshot, port: str, baudrate: int, parity: str) -> HealthReport:
    """'serial link': ERROR while disconnected or failing, WARN while (re-)initialising."""
    if not s.connected:
        level, message = ERROR, f'disconnected: {s.last_error or "not opened yet"}'
    elif s.consecutive_failures >= FAILURES_FOR_ERROR:
        level, message = ERROR, f'{s.consecutive_failures} requests in a row failed'
    elif s.state != Nav200Session.POSITIONING or s.consecutive_failures:
        level, message = WARN, f'{s.state}, recovering'
    else:
        level, message = OK, 'positioning'
    return HealthReport('serial link', level, message, port, {
        'port': port, 'baudrate': baudrate, 'parity': parity, 'connected': s.connected,
        'state': s.state, 'device_version': s.version, 'bytes_rx': s.bytes_rx,
        'bytes_tx': s.bytes_tx, 'position_requests': s.polls, 'frames_ok': s.frames_ok,
        'timeouts': s.timeouts, 'bcc_errors': s.bcc_errors, 'device_errors': s.device_errors,
        'last_device_error': s.last_device_error, 'unexpected_replies': s.unexpected_replies,
        'discarded_bytes': s.discarded_bytes, 'port_errors': s.port_errors,
        'reconnects': max(0, s.opens - 1), 'consecutive_failures': s.consecutive_failures,
        'retries': s.retries, 'reinits': s.reinits, 'parity_check': s.parity_check,
        'line_errors': s.line_errors, 'parity_errors': s.parity_errors,
        'last_error': s.last_error})


def _rate_report(s: SessionSnapshot, target: float, polls: float, port: str) -> HealthReport:
    """'pose rate' of the published fixes, worded as diagnostic_updater's FrequencyStatus.

    `target` is what the device can give (`SessionSnapshot.expected_rate`): polling at 10 Hz
    a scan head that gives one fix per 125 ms revolution yields 8 new fixes a second. Too high
    is more than one fix per request (`polls` a second): a device that measures faster than
    its nominal scan rate is no fault.
    """
    low, high = (1.0 - RATE_TOLERANCE) * target, (1.0 + RATE_TOLERANCE) * polls
    if s.rate_events == 0 or s.rate == 0.0:
        level, message = ERROR, 'No events recorded.'
    elif s.rate < low:
        level, message = WARN, 'Frequency too low.'
    elif s.rate > high:
        level, message = WARN, 'Frequency too high.'
    else:
        level, message = OK, 'Desired frequency met'
    return HealthReport('pose rate', level, message, port, {
        'Events since startup': s.rate_events, 'Duration of window (s)': s.rate_window,
        'Actual frequency (Hz)': s.rate, 'Target frequency (Hz)': target,
        'Minimum acceptable frequency (Hz)': low, 'Maximum acceptable frequency (Hz)': high})


def _quality_report(s: SessionSnapshot, min_quality: int, port: str) -> HealthReport:
    """'position quality' of the last position reply, valid or not."""
    last = s.last_position
    if last is None:
        level, message = ERROR, 'no position reply yet'
    elif not last.is_valid:
        level, message = ERROR, f'no valid fix (quality {last.quality})'
    elif last.quality < min_quality:
        level, message = WARN, f'quality {last.quality} below min_quality'
    else:
        level, message = OK, f'quality {last.quality}, {last.reflectors} reflectors'
    return HealthReport('position quality', level, message, port, {
        'last_quality': last.quality if last else '',
        'last_reflectors': last.reflectors if last else '', 'min_quality': min_quality,
        'fixes_published': s.fixes, 'invalid_fixes': s.invalid_fixes,
        'low_quality_fixes': s.low_quality_fixes, 'repeated_fixes': s.repeated_fixes,
        'implausible_fixes': s.implausible_fixes,
        'last_fix_age_s': NO_AGE if s.last_fix_age is None else s.last_fix_age})


def _speed_report(s: SessionSnapshot, config: DriverConfig, port: str) -> HealthReport:
    """'speed input': OK while the feedback is fresh enough to be sent, else WARN (PP)."""
    if s.feedback_age is None or s.feedback_age > config.feedback_timeout:
        level, message = WARN, 'no fresh drive_feedback: sending PP'
    else:
        level, message = OK, f'sending {config.speed_telegram}'
    sent = s.last_speed_sent
    return HealthReport('speed input', level, message, port, {
        'speed_telegram': config.speed_telegram, 'feedback_messages': s.feedback_messages,
        'feedback_age_s': NO_AGE if s.feedback_age is None else s.feedback_age,
        'feedback_errors': s.feedback_errors, 'speed_requests': s.speed_requests,
        'last_vx': sent[0] if sent else '', 'last_vy': sent[1] if sent else '',
        'last_omega': sent[2] if sent and sent[2] is not None else ''})
