"""The bridge's /diagnostics from hand-made snapshots: pure functions, no threads, no ports.

Levels, messages and keys as docs/plc_bridge.md ("Diagnostics") lists them.
"""
from __future__ import annotations

from dataclasses import replace
import math

import pytest

from forklift_nav.core.health import ERROR, OK, STALE, WARN
from forklift_nav.plc.commander import Hold
from forklift_nav.plc.diagnostics import health_reports
from forklift_nav.plc.protocol import CommandFrame, Fault, Feedback, Reject, StatusBits
from forklift_nav.plc.session import PlcSnapshot

ENABLED = Feedback(seq=7, cmd_seq=3, status=StatusBits.ENABLED, fault=Fault.NONE,
                   reject=Reject.NONE, v=0.5, delta=0.2, delta_rate=0.0, drive_count=5000,
                   steer_count=2086, crc_errors=0)
HEALTHY = PlcSnapshot(
    port='/dev/plc', baudrate=115200, connected=True, opens=1, bytes_rx=2600, bytes_tx=1100,
    port_errors=0, last_error='', command_frame_rate=20.0, feedback_frames=100,
    feedback_rate=25.0, feedback_age=0.01, feedback_down=False, seq_gaps=0, crc_errors=0,
    garbage_bytes=0, new_crc_errors=0, new_garbage_bytes=0, command_age=0.05,
    command_timeout=0.3, stale=False, hold=Hold.NONE, command_rate=10.0, accepted=40,
    refused=dict.fromkeys(('malformed', 'unknown_joint', 'not_finite', 'out_of_range'), 0),
    new_refused=0, last_refusal='', sent=CommandFrame(3, 0.5, 0.2, True), feedback=ENABLED,
    watchdog_trips=0, crc_burst_trips=0, estop_events=0, steer_mismatch=0.0)

LINK_KEYS = ['port', 'baudrate', 'connected', 'opens', 'reconnects', 'bytes_rx', 'bytes_tx',
             'command_frame_rate_hz', 'feedback_frames', 'feedback_rate_hz', 'feedback_age_s',
             'feedback_seq_gaps', 'crc_errors', 'garbage_bytes', 'port_errors', 'last_error',
             'internal_errors', 'last_internal_error']
COMMAND_KEYS = ['command_age_s', 'command_timeout_s', 'stale', 'hold', 'drive_command_rate_hz',
                'accepted', 'last_refusal', 'refused_malformed', 'refused_unknown_joint',
                'refused_not_finite', 'refused_out_of_range']
SENT_KEYS = ['sent_seq', 'sent_v_mps', 'sent_delta_rad', 'sent_enable']
PLC_COUNTS = ['watchdog_trips', 'crc_burst_trips', 'estop_events']
PLC_KEYS = ['enabled', 'estop', 'manual', 'fault', 'watchdog', 'fault_code', 'reject',
            'cmd_seq', 'plc_crc_errors', 'v_mps', 'delta_rad', 'drive_count', 'steer_count',
            'steer_mismatch_rad']


def feedback(status: int = StatusBits.ENABLED, fault: int = Fault.NONE,
             reject: int = Reject.NONE) -> Feedback:
    return replace(ENABLED, status=status, fault=fault, reject=reject)


def levels(snapshot: PlcSnapshot) -> list[tuple[int, str]]:
    return [(r.level, r.message) for r in health_reports(snapshot)]


def test_a_healthy_link_reports_ok_with_the_documented_keys() -> None:
    link, command, plc = health_reports(HEALTHY)
    assert [r.name for r in (link, command, plc)] == ['serial link', 'command', 'plc']
    assert {r.hardware_id for r in (link, command, plc)} == {'/dev/plc'}
    assert (link.level, link.message) == (OK, 'link up')
    assert (command.level, command.message) == (OK, 'following drive_command')
    assert (plc.level, plc.message) == (OK, 'enabled')
    assert list(link.values) == LINK_KEYS
    assert list(command.values) == COMMAND_KEYS + SENT_KEYS
    assert list(plc.values) == PLC_COUNTS + PLC_KEYS
    assert (link.values['reconnects'], command.values['hold']) == (0, 'none')
    assert plc.values['fault_code'] == 'NONE' and plc.values['reject'] == 'NONE'


def test_before_anything_happened() -> None:
    link, command, plc = health_reports(replace(
        HEALTHY, command_age=math.inf, sent=None, feedback=None, feedback_age=math.inf))
    assert (command.level, command.message) == (OK, 'no drive_command yet: PLC kept disabled')
    assert list(command.values) == COMMAND_KEYS                     # nothing sent yet
    assert (plc.level, plc.message) == (STALE, 'no PLC feedback')
    assert list(plc.values) == PLC_COUNTS
    assert link.level == OK


@pytest.mark.parametrize(('changes', 'level', 'message'), [
    ({'connected': False, 'last_error': 'cannot open /dev/plc: gone', 'feedback_down': True},
     ERROR, 'port closed: cannot open /dev/plc: gone'),
    ({'feedback_down': True, 'feedback_age': 0.25, 'new_crc_errors': 2},
     ERROR, 'no feedback from the PLC for 0.25 s'),
    ({'new_crc_errors': 2, 'new_garbage_bytes': 30},
     WARN, '2 CRC errors, 30 garbage bytes since the last report'),
    ({'new_garbage_bytes': 5}, WARN, '0 CRC errors, 5 garbage bytes since the last report'),
    ({'crc_errors': 9, 'garbage_bytes': 40, 'opens': 3}, OK, 'link up'),  # only totals
])
def test_the_serial_link_status(changes: dict, level: int, message: str) -> None:
    assert levels(replace(HEALTHY, **changes))[0] == (level, message)


def test_reconnects_count_the_opens_after_the_first() -> None:
    assert health_reports(replace(HEALTHY, opens=3))[0].values['reconnects'] == 2
    assert health_reports(replace(HEALTHY, opens=0))[0].values['reconnects'] == 0


@pytest.mark.parametrize(('changes', 'level', 'message'), [
    ({'hold': Hold.AWAIT_ZERO, 'new_refused': 1},
     WARN, 'ENABLE held off (await zero speed)'),
    ({'hold': Hold.AWAIT_ZERO, 'stale': True, 'command_age': 0.4},
     ERROR, 'drive_command stale (0.40 s > 0.3 s): sending zero speed'),
    ({'hold': Hold.LINK_TRIP}, WARN, 'ENABLE held off (link trip)'),
    ({'stale': True, 'command_age': 0.4, 'new_refused': 1},
     ERROR, 'drive_command stale (0.40 s > 0.3 s): sending zero speed'),
    ({'new_refused': 2, 'last_refusal': 'not_finite: steering position nan'},
     WARN, '2 drive_command refused (not_finite: steering position nan)'),
    ({'refused': {'malformed': 4, 'unknown_joint': 0, 'not_finite': 0, 'out_of_range': 0}},
     OK, 'following drive_command'),                                # old refusals only
])
def test_the_command_status(changes: dict, level: int, message: str) -> None:
    assert levels(replace(HEALTHY, **changes))[1] == (level, message)


def test_the_command_values_carry_the_refusals_by_kind_and_the_last_frame() -> None:
    values = health_reports(replace(
        HEALTHY, refused={'malformed': 1, 'unknown_joint': 2, 'not_finite': 3,
                          'out_of_range': 4}, sent=CommandFrame(9, 0.0, -0.1, False)))[1].values
    assert [values[f'refused_{k}'] for k in ('malformed', 'unknown_joint', 'not_finite',
                                             'out_of_range')] == [1, 2, 3, 4]
    assert [values[k] for k in SENT_KEYS] == [9, 0.0, -0.1, False]


@pytest.mark.parametrize(('changes', 'level', 'message'), [
    ({'feedback_down': True}, STALE, 'no PLC feedback'),
    ({'feedback': feedback(StatusBits.ESTOP | StatusBits.FAULT, Fault.ESTOP)},
     ERROR, 'EMERGENCY STOP'),
    ({'feedback': feedback(StatusBits.FAULT | StatusBits.WATCHDOG, Fault.WATCHDOG)},
     ERROR, 'fault WATCHDOG'),
    ({'feedback': feedback(StatusBits.FAULT, 0x42)}, ERROR, 'fault UNKNOWN_0x42'),
    ({'feedback': feedback(reject=Reject.SPEED)}, WARN, 'command refused: SPEED'),
    ({'feedback': feedback(StatusBits.MANUAL)}, WARN, 'manual mode'),
    ({'steer_mismatch': -0.02},
     WARN, 'steering count and angle disagree: check steer_counts_per_rad'),
    ({'steer_mismatch': 0.009}, OK, 'enabled'),
    ({'feedback': feedback(0)}, OK, 'disabled'),
])
def test_the_plc_status(changes: dict, level: int, message: str) -> None:
    assert levels(replace(HEALTHY, **changes))[2] == (level, message)


def test_the_plc_values_show_the_last_feedback_and_the_event_counts() -> None:
    values = health_reports(replace(
        HEALTHY, feedback=feedback(StatusBits.FAULT | StatusBits.WATCHDOG, Fault.WATCHDOG),
        watchdog_trips=2, crc_burst_trips=1, estop_events=3))[2].values
    assert [values[k] for k in PLC_COUNTS] == [2, 1, 3]
    assert (values['fault'], values['watchdog'], values['enabled']) == (True, True, False)
    assert values['fault_code'] == 'WATCHDOG'
    assert (values['cmd_seq'], values['drive_count'], values['steer_count']) == (3, 5000, 2086)
