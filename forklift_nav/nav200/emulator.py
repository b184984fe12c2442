"""A SICK NAV200 on a pseudo-terminal, for tests, benchmarks and bring-up without the truck.

Plain Python, no ROS. The emulator answers the telegrams a driver sends the way the public
drivers expect the device to (modes, echoes, error telegrams for what is not allowed), takes its
truth from a *pose source* (a callable returning the truck's O_b pose (x, y, theta) in m/rad)
and reports the scanner head's pose through the configured mounting offset, as a real sensor
would. Faults can be injected on the next replies: garbage, split writes, a bad BCC, dropped or
slow replies, error telegrams, a bad quality byte, and the port vanishing and coming back::

    with Nav200Emulator(lambda: (1.0, 2.0, 0.5), link_path='/tmp/nav200') as emu:
        emu.inject('bad_bcc', count=2)
        ...

Command line, for manual bring-up with a real driver (`forklift_nav.nav200_emulator`)::

    python -m forklift_nav.nav200_emulator --link /tmp/nav200 --pose 1.0 2.0 0.5

Choices where the device's behaviour is not documented (see the protocol note) are marked
*invented*: they are plausible, and a driver must cope with them, but they are not facts.
"""
from __future__ import annotations

from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math
import random
import threading
import time

from forklift_nav import nav200
from forklift_nav.core.geometry import Pose2D, wrap_angle
from forklift_nav.nav200 import CorruptFrame, Position, Telegram
from forklift_nav.nav200.offset_ramp import OffsetRamp
from forklift_nav.ports.pty_device import PtyServer

PoseSource = Callable[[], Sequence[float]]

FAULTS = ('garbage', 'split', 'bad_bcc', 'drop', 'slow', 'error', 'quality')
# How a position request is answered with `scan_period` > 0: at the next scan boundary with a
# fix measured then, or at once with the fix of the last completed revolution (a repeat when
# polled twice within one revolution). Which one the real device does is not documented.
SCAN_ANSWERS = ('boundary', 'latest')
# The setup requests whose answer `setup_delay` holds back (mode changes and the layer).
_SETUP_REQUESTS = frozenset({'SA', 'PA', 'PN', 'PL', 'MA', 'UA', 'DA', 'TA'})

# Error group (F2) of each MODE letter; 'R' (reflector radius) is a command group, not a mode.
_GROUPS = {'S': 2, 'R': 3, 'D': 4, 'U': 5, 'M': 6, 'P': 7, 'T': 8}
_MODES = 'SPMUDT'
# Data lengths of the requests the emulator implements.
_DATA_LENGTHS = {'PN': 1, 'PP': 0, 'Pv': 4, 'Pw': 6, 'PV': 6, 'PL': 1, 'PM': 11, 'PO': 8,
                 'PC': 1, 'SV': 0, 'ST': 0, 'SS': 0}
# Error codes (F1 class, F2 group, F3 spec) the emulator answers with.
_UNKNOWN_COMMAND = (1, 1, 1)
_COMMUNICATION_ERROR = (7, 1, 11)  # a request with a bad BCC (invented: the device may drop it)
# A UART sends into the void when nobody listens; the pty would block once its buffer is full.
_WRITE_TIMEOUT = 1.0


@dataclass(frozen=True)
class SentPosition:
    """One position reply: what the emulator sampled, sent and did to it."""

    sampled: float  # time.monotonic() when the pose source was read
    sampled_wall: float  # time.time() at the same moment (comparable with ROS stamps)
    written: float | None  # time.monotonic() after the last byte was written; None if dropped
    request: str  # 'PP', 'Pv', 'Pw' or 'PV'
    truck: Pose2D  # the O_b pose from the source
    position: Position  # what the telegram carried (the scanner head pose, quality, count)
    fault: str | None  # the fault applied to this reply, if any

    @property
    def intact(self) -> bool:
        """Delivered as a correct, valid fix: what a driver may publish."""
        return (self.written is not None and self.position.is_valid
                and self.fault in (None, 'split', 'garbage'))


@dataclass(frozen=True)
class _Fault:
    kind: str
    delay: float
    code: tuple[int, int, int]
    quality: int
    any_reply: bool


class Nav200Emulator(PtyServer):
    """A NAV200 on a pty; `path` is the port a driver opens. Serves in a background thread.

    `mount` is the scanner head's (x, y, yaw) in the truck frame at O_b, as the driver's
    `mount_x/mount_y/mount_yaw`. `quality` and `reflectors` are what each fix reports, `frozen`
    answers with the last fix bit for bit, `offset` (dx, dy, dtheta) is added to the head's pose
    in the layer frame (fault drills; its `target`, grown in over its `ramp`); all can be
    changed at any time. `strict` refuses to
    switch between two non-standby modes (the real device may or may not: *uncertain*).
    `scan_period` > 0 gives one fix per scan-head revolution (e.g. 0.125 s), answered as
    `scan_answer` says (`SCAN_ANSWERS`); 0 measures and answers at once. `setup_delay` holds
    back the answer to a mode change (`xA`, `PN`) or a layer (`PL`) that long, as the real
    device is slow there (the public drivers wait 5-10 s for them). `log` gets a line per
    telegram.
    """

    def __init__(self, pose_source: PoseSource, link_path: str | None = None,
                 mount: Sequence[float] = (0.0, 0.0, 0.0), quality: int = 95,
                 reflectors: int = 6, *, strict: bool = False, scan_period: float = 0.0,
                 scan_answer: str = 'boundary', setup_delay: float = 0.0,
                 layers: Sequence[int] = (0,), version: tuple[int, int, int] = (1, 3, 2),
                 version_text: str = 'NAV200 emulator', serial_number: int = 4711,
                 seed: int = 0, log: Callable[[str], None] | None = None) -> None:
        if len(mount) != 3 or not all(math.isfinite(v) for v in mount):
            raise ValueError(f'mount must be three finite numbers (x, y, yaw), not {mount!r}')
        if scan_period < 0.0 or setup_delay < 0.0:
            raise ValueError('scan_period and setup_delay must be >= 0')
        if scan_answer not in SCAN_ANSWERS:
            raise ValueError(f'scan_answer must be one of {SCAN_ANSWERS}, not {scan_answer!r}')
        self.pose_source = pose_source
        self.mount = Pose2D(*(float(v) for v in mount))
        self.quality = quality
        self.reflectors = reflectors
        self.frozen, self.offset = False, OffsetRamp()
        self._last_fix: tuple[Pose2D, Position] | None = None
        self._scan: tuple[int, float, float, Pose2D, Position] | None = None
        self.strict = strict
        self.scan_period = scan_period
        self.scan_answer = scan_answer
        self.setup_delay = setup_delay
        self.layers = frozenset(layers)
        self.version = version
        self.version_text = version_text.encode('ascii', errors='replace')[:nav200.MAX_DATA]
        self.serial_number = serial_number
        self._log = log
        self._rng = random.Random(seed)
        super().__init__(link_path, 'nav200-emulator')
        self._parser = nav200.StreamParser()
        self._faults: deque[_Fault] = deque()
        self._fault_lock = threading.Lock()
        self._epoch = time.monotonic()
        self.mode = 'S'  # power-on mode: probably standby (uncertain)
        self.layer = min(self.layers) if self.layers else 0
        self.sliding_mean = 0
        self.requests: Counter[str] = Counter()
        self.last_speed: nav200.SpeedInput | None = None
        self.last_set_pose: nav200.LayerPose | None = None
        self.sent_positions: deque[SentPosition] = deque(maxlen=100_000)
        self.garbage_bytes = 0
        self.bad_requests = 0
        self.source_errors = 0
        self.last_source_error = ''

    # -- fault injection ------------------------------------------------------------------

    def inject(self, fault: str, count: int = 1, *, delay: float = 1.0,
               code: tuple[int, int, int] = (1, 7, 9), quality: int = -1,
               any_reply: bool = False) -> None:
        """Apply `fault` to the next `count` position replies (or to any reply, `any_reply`).

        Faults queue up in order. Kinds: ``'garbage'`` (random bytes, with stray 0x02 and
        partial headers, before the reply), ``'split'`` (the reply in small pieces a few ms
        apart), ``'bad_bcc'`` (a data byte flipped, so the BCC fails and the content is
        wrong), ``'drop'`` (no reply), ``'slow'`` (reply `delay` s late, with the pose sampled
        on time), ``'error'`` (an error telegram with `code` = (F1, F2, F3)), ``'quality'``
        (the fix reports `quality`, e.g. -1; invalid codes carry a zero pose).
        """
        if fault not in FAULTS:
            raise ValueError(f'unknown fault {fault!r}; one of {FAULTS}')
        if count < 1 or delay < 0.0:
            raise ValueError('count must be >= 1 and delay >= 0')
        entry = _Fault(fault, delay, code, quality, any_reply)
        with self._fault_lock:
            self._faults.extend([entry] * count)

    @property
    def pending_faults(self) -> int:
        """Injected faults not applied yet."""
        with self._fault_lock:
            return len(self._faults)

    def clear_faults(self) -> None:
        """Forget the faults not applied yet."""
        with self._fault_lock:
            self._faults.clear()

    def unplug(self) -> None:
        """The USB adapter is pulled: pty and symlink go away (the device keeps its mode)."""
        self._call(self._unplug)

    def replug(self) -> None:
        """The adapter comes back: a new pty behind the same symlink."""
        self._call(self._device.replug)

    def _unplug(self) -> None:
        self._device.unplug()
        self._parser.reset()

    def _call(self, action: Callable[[], None]) -> None:
        # Closing the pty's descriptors under the serving thread's select() would race.
        if not self._worker.call(action, timeout=5.0):
            raise RuntimeError('the emulator thread did not respond')

    # -- serving --------------------------------------------------------------------------

    def _serve(self) -> None:
        worker = self._worker
        while not worker.stopping:
            worker.run_calls()
            data = self._device.read(1.0, worker.wake_fd)  # a call or `stop` wakes it
            worker.drain()
            if not data:
                continue
            for item in self._parser.feed(data):
                if worker.stopping:
                    break
                if isinstance(item, CorruptFrame):
                    self.bad_requests += 1
                    self._note(f'bad BCC in request {item.raw.hex(" ")}')
                    mode = chr(item.raw[2])
                    self._send(nav200.error_reply(mode, chr(item.raw[3]), *_COMMUNICATION_ERROR),
                               None)
                else:
                    self._handle(item)

    def _handle(self, request: Telegram) -> None:
        self.requests[request.code] += 1
        self._note(f'<- {request.code} {request.data.hex(" ")}')
        if request.code in nav200.POSITION_REQUESTS and self._check(request) is None:
            self._answer_position(request)
            return
        reply = self._answer(request)
        if self.setup_delay > 0.0 and request.code in _SETUP_REQUESTS:
            self._worker.wait(self.setup_delay)
        self._send(reply, request)

    def _error(self, request: Telegram, codes: tuple[int, int, int]) -> Telegram:
        return nav200.error_reply(request.mode, request.func, *codes)

    def _check(self, request: Telegram) -> Telegram | None:
        """The error telegram a request deserves in the current mode, or None if it is fine."""
        code, mode = request.code, request.mode
        if mode not in _GROUPS:
            return self._error(request, _UNKNOWN_COMMAND)
        group = _GROUPS[mode]
        if (request.func == 'A' and mode in _MODES) or code == 'PN':
            # xA has no data; PN carries a sliding-mean depth of 1..255.
            valid_data = (len(request.data) == 1 and request.data[0] > 0 if code == 'PN'
                          else not request.data)
            if not valid_data:
                return self._error(request, (1, group, 6))
            if self.strict and mode not in ('S', self.mode) and self.mode != 'S':
                # Invented: "wrong command" in the current mode's group.
                return self._error(request, (1, _GROUPS[self.mode], 3))
            return None
        if code not in _DATA_LENGTHS:
            return self._error(request, (1, group, 2))
        if len(request.data) != _DATA_LENGTHS[code]:
            return self._error(request, (1, group, 6))
        if self.mode != mode:
            # Invented: a positioning (standby) command outside its mode is a "wrong command".
            return self._error(request, (1, group, 3))
        if code in ('PL', 'PM') and request.data[0] not in self.layers:
            return self._error(request, (1, group, 8))
        return None

    def _answer(self, request: Telegram) -> Telegram:
        error = self._check(request)
        if error is not None:
            return error
        code = request.code
        if code == 'PN':
            self.mode, self.sliding_mean = 'P', nav200.decode_sliding_mean(request)
            return Telegram('P', 'A')
        if request.func == 'A':
            self.mode = request.mode
            return request
        if code == 'PL':
            self.layer = nav200.decode_layer(request)
            return request
        if code == 'PM':
            self.last_set_pose = nav200.decode_set_pose(request)
            self.layer = self.last_set_pose.layer
            return request
        if code == 'SV':
            return Telegram('S', 'V', bytes(self.version))
        if code == 'ST':
            return Telegram('S', 'T', self.version_text)
        if code == 'SS':
            return Telegram('S', 'S', (self.serial_number & 0xFFFF).to_bytes(2, 'little'))
        return request  # PO, PC: echo

    def _answer_position(self, request: Telegram) -> None:
        if request.code != 'PP':
            self.last_speed = nav200.decode_speed(request)
        fault = self._take_fault(position=True)
        quality = fault.quality if fault and fault.kind == 'quality' else None
        if self.scan_period > 0.0 and self.scan_answer == 'latest':
            sampled, sampled_wall, truck, position = self._latest_scan(quality)
        else:
            if self.scan_period > 0.0:
                elapsed = time.monotonic() - self._epoch
                self._worker.wait(self.scan_period - elapsed % self.scan_period)
            sampled, sampled_wall = time.monotonic(), time.time()
            truck, position = self._fix(quality)
        reply = nav200.position_reply(position)
        written = self._send(reply, request, fault)
        self.sent_positions.append(SentPosition(
            sampled, sampled_wall, written, request.code, truck, position,
            fault.kind if fault else None))

    def _latest_scan(self, quality: int | None) -> tuple[float, float, Pose2D, Position]:
        """The fix of the current revolution: measured at its first request, then repeated."""
        revolution = int((time.monotonic() - self._epoch) // self.scan_period)
        if self._scan is None or self._scan[0] != revolution or quality is not None:
            sampled, sampled_wall = time.monotonic(), time.time()
            truck, position = self._fix(quality)
            self._scan = revolution, sampled, sampled_wall, truck, position
        return self._scan[1:]

    def _fix(self, quality: int | None) -> tuple[Pose2D, Position]:
        """Read the pose source and build the fix; a failing source gives "no position"."""
        if self.frozen and self._last_fix is not None and quality is None:
            return self._last_fix  # the same Position encodes to the same bytes
        quality = self.quality if quality is None else quality
        try:
            truck = Pose2D(*(float(v) for v in self.pose_source()))
            head, (dx, dy, dtheta) = nav200.scanner_pose(truck, self.mount), self.offset.now()
            position = Position(head.x + dx, head.y + dy, wrap_angle(head.theta + dtheta),
                                quality, self.reflectors)
            if position.is_valid:
                nav200.position_reply(position)  # raises if it does not fit the telegram
                self._last_fix = truck, position
                return truck, position
        except Exception as exc:
            self.source_errors += 1
            self.last_source_error = f'{type(exc).__name__}: {exc}'
            truck = Pose2D(math.nan, math.nan, math.nan)
            quality = nav200.QUALITY_NO_FIX if 0 <= quality <= nav200.QUALITY_MAX else quality
        # Without a fix the device's x/y/heading are undocumented; zeros make a driver that
        # publishes them anyway easy to catch.
        return truck, Position(0.0, 0.0, 0.0, quality, 0)

    def _take_fault(self, position: bool) -> _Fault | None:
        with self._fault_lock:
            if self._faults and (position or self._faults[0].any_reply):
                return self._faults.popleft()
        return None

    def _send(self, reply: Telegram, request: Telegram | None,
              fault: _Fault | None = None) -> float | None:
        """Write a reply, applying `fault` (taken here for non-position replies)."""
        if fault is None and request is not None and request.code not in nav200.POSITION_REQUESTS:
            fault = self._take_fault(position=False)
        kind = fault.kind if fault else None
        if kind == 'drop':
            self._note(f'-> {reply.code} dropped')
            return None
        if fault is not None and fault.kind == 'error' and request is not None:
            reply = self._error(request, fault.code)
        raw = bytearray(reply.encode())
        if kind == 'bad_bcc':
            raw[4 if len(raw) > nav200.MIN_LENGTH else -1] ^= 0x55
        if fault is not None and fault.kind == 'slow':
            self._worker.wait(fault.delay)
        if kind == 'garbage':
            garbage = self._garbage()
            self.garbage_bytes += len(garbage)
            self._device.write(garbage, _WRITE_TIMEOUT)
        if kind == 'split':
            pieces, index = [], 0
            while index < len(raw):
                step = self._rng.randint(1, 4)
                pieces.append(bytes(raw[index:index + step]))
                index += step
            for piece in pieces[:-1]:
                self._device.write(piece, _WRITE_TIMEOUT)
                self._worker.wait(0.002)
            self._device.write(pieces[-1], _WRITE_TIMEOUT)
        else:
            self._device.write(bytes(raw), _WRITE_TIMEOUT)
        written = time.monotonic()
        self._note(f'-> {reply.code} {reply.data.hex(" ")}' + (f' [{kind}]' if kind else ''))
        return written

    def _garbage(self) -> bytes:
        """Random bytes with stray STX, then maybe a tail that looks like the start of a frame."""
        body = bytearray(self._rng.randbytes(self._rng.randint(3, 24)))
        for _ in range(self._rng.randint(1, 3)):
            body[self._rng.randrange(len(body))] = nav200.STX
        tail = self._rng.choice((b'', b'\x02', b'\x02\xf0', b'\x02\x11\x50\x50'))
        return bytes(body) + tail

    def _note(self, line: str) -> None:
        if self._log is not None:
            self._log(line)

