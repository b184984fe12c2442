"""The PLC bridge's `/diagnostics` as pure functions of a `plc.snapshot.PlcSnapshot`. No ROS.

Three tasks, as docs/plc_bridge.md ("Diagnostics") lists them: 'serial link', 'command' and
'plc', each with the port as hardware id. The node publishes them through
`forklift_nav.ros.diagnostics.DiagnosticsPublisher`.
"""
from __future__ import annotations

import math

from forklift_nav.core.health import ERROR, HealthReport, OK, STALE, WARN
from forklift_nav.plc.commander import Hold
from forklift_nav.plc.protocol import code_name, Fault, Reject
from forklift_nav.plc.snapshot import PlcSnapshot

STEER_MISMATCH = 0.01        # [rad] steering count vs angle: the scaling parameter is wrong


def health_reports(s: PlcSnapshot) -> list[HealthReport]:
    """The three statuses of the bridge for one snapshot."""
    return [link_report(s), command_report(s), plc_report(s)]


def link_report(s: PlcSnapshot) -> HealthReport:
    """'serial link': the port, the feedback stream and the line's errors."""
    if not s.connected:
        level, message = ERROR, f'port closed: {s.last_error}'
    elif s.feedback_down:
        level, message = ERROR, f'no feedback from the PLC for {s.feedback_age:.2f} s'
    elif s.new_crc_errors or s.new_garbage_bytes:
        level, message = WARN, (f'{s.new_crc_errors} CRC errors, {s.new_garbage_bytes} '
                                'garbage bytes since the last report')
    else:
        level, message = OK, 'link up'
    return HealthReport('serial link', level, message, s.port, {
        'port': s.port, 'baudrate': s.baudrate, 'connected': s.connected, 'opens': s.opens,
        'reconnects': max(0, s.opens - 1), 'bytes_rx': s.bytes_rx, 'bytes_tx': s.bytes_tx,
        'command_frame_rate_hz': s.command_frame_rate, 'feedback_frames': s.feedback_frames,
        'feedback_rate_hz': s.feedback_rate, 'feedback_age_s': s.feedback_age,
        'feedback_seq_gaps': s.seq_gaps, 'crc_errors': s.crc_errors,
        'garbage_bytes': s.garbage_bytes, 'port_errors': s.port_errors,
        'last_error': s.last_error, 'internal_errors': s.internal_errors,
        'last_internal_error': s.last_internal_error})


def command_report(s: PlcSnapshot) -> HealthReport:
    """'command': what drive_command gives and what went to the PLC last.

    A blocked drive_command (a publisher other than the commander) is an ERROR: something in
    the graph tries to drive the truck. So is a stale one: the commander has gone silent
    (stopped, paused, cut off) and the truck stops on the bridge's watchdog path.
    """
    if s.blocked:
        level, message = ERROR, f'drive_command blocked: {s.blocked}'
    elif s.stale:
        level, message = ERROR, (f'drive_command stale ({s.command_age:.2f} s > '
                                 f'{s.command_timeout} s): sending zero speed')
    elif s.hold is not Hold.NONE:
        level, message = WARN, f'ENABLE held off ({s.hold.value})'
    elif s.new_refused:
        level, message = WARN, f'{s.new_refused} drive_command refused ({s.last_refusal})'
    elif math.isinf(s.command_age):
        level, message = OK, 'no drive_command yet: PLC kept disabled'
    else:
        level, message = OK, 'following drive_command'
    values: dict[str, object] = {
        'command_age_s': s.command_age, 'command_timeout_s': s.command_timeout,
        'stale': s.stale, 'hold': s.hold.value, 'drive_command_rate_hz': s.command_rate,
        'accepted': s.accepted, 'last_refusal': s.last_refusal}
    values.update({f'refused_{kind}': count for kind, count in s.refused.items()})
    if s.sent is not None:
        values.update({'sent_seq': s.sent.seq, 'sent_v_mps': s.sent.v,
                       'sent_delta_rad': s.sent.delta, 'sent_enable': s.sent.enable})
    if s.blocked:                                   # only while it lasts, as the message
        values['blocked'] = s.blocked
    return HealthReport('command', level, message, s.port, values)


def plc_report(s: PlcSnapshot) -> HealthReport:
    """'plc': the PLC's own state from its last feedback frame."""
    fb = s.feedback
    if fb is None or s.feedback_down:
        level, message = STALE, 'no PLC feedback'
    elif fb.estop:
        level, message = ERROR, 'EMERGENCY STOP'
    elif fb.fault:
        level, message = ERROR, f'fault {code_name(Fault, fb.fault)}'
    elif fb.reject:
        level, message = WARN, f'command refused: {code_name(Reject, fb.reject)}'
    elif fb.manual:
        level, message = WARN, 'manual mode'
    elif abs(s.steer_mismatch) > STEER_MISMATCH:
        level, message = WARN, 'steering count and angle disagree: check steer_counts_per_rad'
    else:
        level, message = OK, 'enabled' if fb.enabled else 'disabled'
    values: dict[str, object] = {'watchdog_trips': s.watchdog_trips,
                                 'crc_burst_trips': s.crc_burst_trips,
                                 'estop_events': s.estop_events}
    if fb is not None:
        values.update({
            'enabled': fb.enabled, 'estop': fb.estop, 'manual': fb.manual,
            'fault': fb.faulted, 'watchdog': fb.watchdog,
            'fault_code': code_name(Fault, fb.fault), 'reject': code_name(Reject, fb.reject),
            'cmd_seq': fb.cmd_seq, 'plc_crc_errors': fb.crc_errors,
            'v_mps': fb.v, 'delta_rad': fb.delta, 'drive_count': fb.drive_count,
            'steer_count': fb.steer_count, 'steer_mismatch_rad': s.steer_mismatch})
    return HealthReport('plc', level, message, s.port, values)
