"""The NAV200 driver's diagnostics (`forklift_nav.nav200.diagnostics`) on hand-made snapshots.

Pure: no session, no port, no DDS. Each level of each task, and the keys docs/nav200_driver.md
("Diagnostics") lists.
"""
from __future__ import annotations

import dataclasses

import pytest

from forklift_nav.core.health import ERROR, HealthReport, OK, WARN
from forklift_nav.nav200 import Position
from forklift_nav.nav200.diagnostics import FAILURES_FOR_ERROR, health_reports
from forklift_nav.nav200.driver_config import DriverConfig
from forklift_nav.nav200.session_snapshot import SessionSnapshot

PORT = '/dev/nav200'

# A session positioning at 10 Hz with good fixes, the speed input running on fresh feedback.
HEALTHY = SessionSnapshot(
    state='positioning', version='1.3.2 NAV200 emulator', polls=120, frames_ok=125,
    timeouts=2, bcc_errors=1, device_errors=1, last_device_error='no reflectors in layer',
    unexpected_replies=0, discarded_bytes=7, consecutive_failures=0, retries=3, reinits=1,
    parity_check='on (INPCK, PARMRK)', line_errors=1, parity_errors=1, fixes=110,
    invalid_fixes=3, low_quality_fixes=4, repeated_fixes=5, implausible_fixes=1,
    expected_rate=10.0, last_position=Position(1.0, 2.0, 0.5, 95, 6),
    last_fix_age=0.04, rate=10.0, rate_window=2.0, rate_events=110, connected=True,
    bytes_rx=2100, bytes_tx=900, opens=2, last_error='', port_errors=3, feedback_messages=40,
    feedback_age=0.02, feedback_errors=1, speed_requests=35, last_speed_sent=(0.5, 0.0, -0.1))
SPEED_INPUT = DriverConfig.defaults(use_speed_input=True, feedback_timeout=0.3)

LINK_KEYS = ['port', 'baudrate', 'parity', 'connected', 'state', 'device_version', 'bytes_rx',
             'bytes_tx', 'position_requests', 'frames_ok', 'timeouts', 'bcc_errors',
             'device_errors', 'last_device_error', 'unexpected_replies', 'discarded_bytes',
             'port_errors', 'reconnects', 'consecutive_failures', 'retries', 'reinits',
             'parity_check', 'line_errors', 'parity_errors', 'last_error']
RATE_KEYS = ['Events since startup', 'Duration of window (s)', 'Actual frequency (Hz)',
             'Target frequency (Hz)', 'Minimum acceptable frequency (Hz)',
             'Maximum acceptable frequency (Hz)']
QUALITY_KEYS = ['last_quality', 'last_reflectors', 'min_quality', 'fixes_published',
                'invalid_fixes', 'low_quality_fixes', 'repeated_fixes', 'implausible_fixes',
                'last_fix_age_s']
SPEED_KEYS = ['speed_telegram', 'feedback_messages', 'feedback_age_s', 'feedback_errors',
              'speed_requests', 'last_vx', 'last_vy', 'last_omega']


def report(task: str, config: DriverConfig = SPEED_INPUT, **changes: object) -> HealthReport:
    """The status of one task for HEALTHY with `changes`."""
    reports = health_reports(dataclasses.replace(HEALTHY, **changes), config, port=PORT,
                             baudrate=19200, parity='even')
    return {r.name: r for r in reports}[task]


def test_a_healthy_session_reports_every_task_ok_with_the_documented_keys() -> None:
    reports = health_reports(HEALTHY, SPEED_INPUT, port=PORT, baudrate=19200, parity='even')
    assert [(r.name, r.level, r.message) for r in reports] == [
        ('serial link', OK, 'positioning'), ('pose rate', OK, 'Desired frequency met'),
        ('position quality', OK, 'quality 95, 6 reflectors'), ('speed input', OK, 'sending Pw')]
    assert all(r.hardware_id == PORT for r in reports)
    assert [list(r.values) for r in reports] == [LINK_KEYS, RATE_KEYS, QUALITY_KEYS, SPEED_KEYS]
    link, rate, quality, speed = (r.values for r in reports)
    assert link == {
        'port': PORT, 'baudrate': 19200, 'parity': 'even', 'connected': True,
        'state': 'positioning', 'device_version': '1.3.2 NAV200 emulator', 'bytes_rx': 2100,
        'bytes_tx': 900, 'position_requests': 120, 'frames_ok': 125, 'timeouts': 2,
        'bcc_errors': 1, 'device_errors': 1, 'last_device_error': 'no reflectors in layer',
        'unexpected_replies': 0, 'discarded_bytes': 7, 'port_errors': 3, 'reconnects': 1,
        'consecutive_failures': 0, 'retries': 3, 'reinits': 1,
        'parity_check': 'on (INPCK, PARMRK)', 'line_errors': 1, 'parity_errors': 1,
        'last_error': ''}
    assert rate == {'Events since startup': 110, 'Duration of window (s)': 2.0,
                    'Actual frequency (Hz)': 10.0, 'Target frequency (Hz)': 10.0,
                    'Minimum acceptable frequency (Hz)': 9.0,
                    'Maximum acceptable frequency (Hz)': 11.0}
    assert quality == {'last_quality': 95, 'last_reflectors': 6, 'min_quality': 50,
                       'fixes_published': 110, 'invalid_fixes': 3, 'low_quality_fixes': 4,
                       'repeated_fixes': 5, 'implausible_fixes': 1, 'last_fix_age_s': 0.04}
    assert speed == {'speed_telegram': 'Pw', 'feedback_messages': 40, 'feedback_age_s': 0.02,
                     'feedback_errors': 1, 'speed_requests': 35, 'last_vx': 0.5,
                     'last_vy': 0.0, 'last_omega': -0.1}


def test_without_the_speed_input_there_is_no_speed_task() -> None:
    reports = health_reports(HEALTHY, DriverConfig.defaults(), port=PORT, baudrate=9600,
                             parity='none')
    assert [r.name for r in reports] == ['serial link', 'pose rate', 'position quality']
    assert (reports[0].values['baudrate'], reports[0].values['parity']) == (9600, 'none')


@pytest.mark.parametrize(('changes', 'level', 'message'), [
    ({'connected': False, 'last_error': 'cannot open /dev/nav200: No such file',
      'consecutive_failures': 5}, ERROR, 'disconnected: cannot open /dev/nav200: No such file'),
    ({'connected': False, 'opens': 0}, ERROR, 'disconnected: not opened yet'),
    ({'consecutive_failures': FAILURES_FOR_ERROR, 'state': 'initialising'}, ERROR,
     f'{FAILURES_FOR_ERROR} requests in a row failed'),
    ({'consecutive_failures': FAILURES_FOR_ERROR - 1}, WARN, 'positioning, recovering'),
    ({'state': 'initialising'}, WARN, 'initialising, recovering'),
    ({}, OK, 'positioning'),
])
def test_serial_link_levels(changes: dict, level: int, message: str) -> None:
    status = report('serial link', **changes)
    assert (status.level, status.message) == (level, message)
    assert status.values['reconnects'] == max(0, changes.get('opens', HEALTHY.opens) - 1)


@pytest.mark.parametrize(('changes', 'level', 'message'), [
    ({'rate_events': 0, 'rate': 0.0}, ERROR, 'No events recorded.'),
    ({'rate': 0.0}, ERROR, 'No events recorded.'),   # fixes once, none in the window
    ({'rate': 8.99}, WARN, 'Frequency too low.'),
    ({'rate': 11.01}, WARN, 'Frequency too high.'),
    ({'rate': 9.0}, OK, 'Desired frequency met'),
    ({'rate': 11.0}, OK, 'Desired frequency met'),
])
def test_pose_rate_levels_within_ten_percent_of_the_target(changes: dict, level: int,
                                                           message: str) -> None:
    status = report('pose rate', **changes)
    assert (status.level, status.message) == (level, message)
    assert status.values['Actual frequency (Hz)'] == changes['rate']


def test_pose_rate_is_judged_against_what_the_scan_head_can_give() -> None:
    # 10 Hz polls of an 8 Hz scan head: 8 new fixes a second are all there is.
    config = DriverConfig.defaults(rate=10.0)
    assert config.expected_rate == 8.0
    status = report('pose rate', config, rate=8.0, expected_rate=config.expected_rate)
    assert (status.level, status.message) == (OK, 'Desired frequency met')
    assert status.values['Target frequency (Hz)'] == 8.0
    status = report('pose rate', config, rate=6.0, expected_rate=config.expected_rate)
    assert (status.level, status.message) == (WARN, 'Frequency too low.')
    # A device that answers every 10 Hz request with a new fix is fine; more is not.
    assert report('pose rate', config, rate=10.0, expected_rate=8.0).level == OK
    assert report('pose rate', config, rate=11.5, expected_rate=8.0).level == WARN
    assert DriverConfig.defaults(rate=5.0).expected_rate == 5.0
    assert status.values['Minimum acceptable frequency (Hz)'] == pytest.approx(7.2)


@pytest.mark.parametrize(('position', 'level', 'message'), [
    (None, ERROR, 'no position reply yet'),
    (Position(0.0, 0.0, 0.0, -1, 0), ERROR, 'no valid fix (quality -1)'),
    (Position(0.0, 0.0, 0.0, -2, 0), ERROR, 'no valid fix (quality -2)'),
    (Position(1.0, 2.0, 0.5, 49, 3), WARN, 'quality 49 below min_quality'),
    (Position(1.0, 2.0, 0.5, 50, 3), OK, 'quality 50, 3 reflectors'),
])
def test_position_quality_levels(position: Position | None, level: int, message: str) -> None:
    status = report('position quality', last_position=position)
    assert (status.level, status.message) == (level, message)
    expected = ('', '') if position is None else (position.quality, position.reflectors)
    assert (status.values['last_quality'], status.values['last_reflectors']) == expected


def test_position_quality_before_the_first_fix_has_no_age() -> None:
    status = report('position quality', last_fix_age=None, fixes=0)
    assert status.values['last_fix_age_s'] == -1.0 and status.values['fixes_published'] == 0
    assert report('position quality', DriverConfig.defaults(min_quality=96)).level == WARN


@pytest.mark.parametrize(('feedback_age', 'level', 'message'), [
    (None, WARN, 'no fresh drive_feedback: sending PP'),
    (0.31, WARN, 'no fresh drive_feedback: sending PP'),
    (0.3, OK, 'sending Pw'),
])
def test_speed_input_levels_follow_the_feedback_age(feedback_age: float | None, level: int,
                                                    message: str) -> None:
    status = report('speed input', feedback_age=feedback_age)
    assert (status.level, status.message) == (level, message)
    assert status.values['feedback_age_s'] == (-1.0 if feedback_age is None else feedback_age)


def test_speed_input_names_the_telegram_and_what_was_last_sent() -> None:
    pv = dataclasses.replace(SPEED_INPUT, speed_telegram='Pv')
    status = report('speed input', pv, last_speed_sent=(0.25, -0.5, None))
    assert (status.level, status.message) == (OK, 'sending Pv')
    assert [status.values[k] for k in ('speed_telegram', 'last_vx', 'last_vy', 'last_omega')] \
        == ['Pv', 0.25, -0.5, '']
    nothing = report('speed input', last_speed_sent=None, speed_requests=0).values
    assert (nothing['last_vx'], nothing['last_vy'], nothing['last_omega']) == ('', '', '')
