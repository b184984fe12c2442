"""`plant_simulator`: the truck of Section 5.1 standing in for the hardware.

Two modes (parameter `mode`):
- `hardware` (default): the simulated truck behind two pseudo-terminals, a NAV200 emulator and
  a PLC emulator, so the real `nav200_driver` and `plc_bridge` run against it unchanged. Their
  ports are the stable symlinks `nav200_link` and `plc_link` (announced in the log). The PLC
  emulator runs the 100 Hz inner loop and moves the truck body in lock-step with it; the NAV200
  emulator reports the body's pose with the bounded uniform noise of Section 5.1 (`noise_model`:
  a fresh draw per reading, or one offset per run from `seed`). Real time.
- `direct`: no serial links; the simulator itself publishes `pose` (as the driver would) and
  takes `drive_command` (as the bridge would, with its command timeout), publishes
  `drive_feedback`, and publishes `/clock`, `time_scale` times faster than real time, for nodes
  run with `use_sim_time:=true`.
Both publish the true pose of O_b on `sim/true_pose` for evaluation, and on `sim/true_odom`
(nav_msgs/Odometry, `map` -> `base_link`) with the twist of O_b in the body frame, the mean of
the model's last step, stamped with the body's own time (the node clock at start plus the
simulated seconds since; /clock's time in direct mode): speeds and accelerations come from the
model, not from differentiated, jittered samples. For fault drills (`bringup --drill`), in
hardware mode the services `~/nav200_connected` and `~/plc_connected` (std_srvs/SetBool) pull
and plug back the emulated serial cables, and the run-time parameters `drill.pose_freeze` and
`drill.pose_offset_{x,y,theta}` freeze or offset what the NAV200 emulator reports (an offset
grown in over `drill.pose_offset_ramp` seconds).
"""
from __future__ import annotations

import math
from pathlib import Path
import threading
import time
from typing import Any

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from forklift_nav.core.drive_joints import DriveJoints, JointStateRefused
from forklift_nav.core.geometry import Pose2D
from forklift_nav.core.health import HealthReport, OK
from forklift_nav.nav200.emulator import Nav200Emulator
from forklift_nav.plc.emulator import PlcEmulator
from forklift_nav.ros import diagnostics, topic_qos
from forklift_nav.ros.messages import drive_feedback_message, pose_message, read_drive_command
from forklift_nav.ros.node_main import run_node
from forklift_nav.ros.parameters import declare, ParameterGuard
from forklift_nav.sim.parameters import DRILL, PLANT_SIMULATOR
from forklift_nav.sim.plant import Actuators, Body, PlantParams, PoseNoise


class PlantSimulator(Node):
    """The truck body and actuators, wired to emulators (hardware) or topics (direct)."""

    def __init__(self) -> None:
        super().__init__(PLANT_SIMULATOR.node)
        p = declare(self, PLANT_SIMULATOR)
        self._check(p)
        self.p = p
        self._joints = DriveJoints.from_params(p)
        self.plant = PlantParams.from_params(p)
        self.actuators = Actuators(self.plant)
        self.body = Body(self.plant, float(p['start.x']), float(p['start.y']),
                         float(p['start.theta']), slip=bool(p['slip']))
        self._lock = threading.Lock()
        self._noise = PoseNoise(self.plant, p['noise_model'], int(p['seed']))
        # The body's own time and its twist in the body frame over the last step.
        self._body_epoch_ns = 0 if p['mode'] == 'direct' else self.get_clock().now().nanoseconds
        self._body_ns = 0
        self._twist = (0.0, 0.0, 0.0)
        self._true_pub = self.create_publisher(PoseStamped, 'sim/true_pose',
                                               topic_qos.MEASUREMENT)
        self._odom_pub = self.create_publisher(Odometry, 'sim/true_odom', topic_qos.MEASUREMENT)
        self.nav200: Nav200Emulator | None = None
        self.plc: PlcEmulator | None = None
        if p['mode'] == 'hardware':
            self._start_hardware()
        else:
            self._start_direct()
        self.create_timer(1.0 / p['true_pose_rate'], self._publish_true_pose)
        self._guard = ParameterGuard(self, PLANT_SIMULATOR, p, self._check, self._apply)
        self._diagnostics = diagnostics.DiagnosticsPublisher(self, self._report)

    # --- fault drills ------------------------------------------------------------------

    @staticmethod
    def _check(p: dict[str, Any]) -> None:
        """Refuse drill values in direct mode: they act on the NAV200 emulator."""
        if p['mode'] != 'hardware' and any(p[d.name] != d.default for d in DRILL):
            raise ValueError('the drill.* parameters act on the NAV200 emulator: hardware '
                             'mode only')

    def _apply(self, values: dict[str, Any], changes: list[Parameter] | None = None) -> None:
        if self.nav200 is None:
            return
        self.nav200.frozen = bool(values['drill.pose_freeze'])
        self.nav200.offset.ramp = values['drill.pose_offset_ramp']
        self.nav200.offset.target = Pose2D(values['drill.pose_offset_x'],
                                           values['drill.pose_offset_y'],
                                           values['drill.pose_offset_theta'])
        rate = values['drill.pose_rate']
        self.nav200.scan_period = 1.0 / rate if rate > 0.0 else values['nav200_scan_period']
        if changes:
            offset = self.nav200.offset.target
            self.get_logger().warning(
                f'drill: NAV200 {"frozen" if self.nav200.frozen else "live"}, offset '
                f'({offset.x:g} m, {offset.y:g} m, {offset.theta:g} rad, grown in over '
                f'{self.nav200.offset.ramp:g} s)')

    # --- hardware mode -----------------------------------------------------------------

    def _start_hardware(self) -> None:
        p = self.p
        for link in (p['nav200_link'], p['plc_link']):
            Path(link).parent.mkdir(parents=True, exist_ok=True)
        self.plc = PlcEmulator(self.actuators, link_path=p['plc_link'],
                               on_step=self._advance).start()
        self.nav200 = Nav200Emulator(self.measure, link_path=p['nav200_link'],
                                     mount=(p['mount_x'], p['mount_y'], p['mount_yaw']),
                                     scan_period=p['nav200_scan_period'],
                                     seed=int(p['seed'])).start()
        self._apply(p)
        self.create_service(SetBool, '~/nav200_connected', self._on_nav200_cable)
        self.create_service(SetBool, '~/plc_connected', self._on_plc_cable)
        self.get_logger().info(
            f"truck at ({p['start.x']}, {p['start.y']}, {p['start.theta']}); "
            f"NAV200 emulator on {self.nav200.path}, PLC emulator on {self.plc.path}")

    def _on_nav200_cable(self, request: SetBool.Request,
                         response: SetBool.Response) -> SetBool.Response:
        (self.nav200.replug if request.data else self.nav200.unplug)()
        return self._cable('NAV200', request, response)

    def _on_plc_cable(self, request: SetBool.Request,
                      response: SetBool.Response) -> SetBool.Response:
        (self.plc.replug if request.data else self.plc.unplug)()
        return self._cable('PLC', request, response)

    def _cable(self, device: str, request: SetBool.Request,
               response: SetBool.Response) -> SetBool.Response:
        state = 'plugged in' if request.data else 'pulled'
        response.success, response.message = True, f'{device} cable {state}'
        self.get_logger().warning(response.message)
        return response

    def _advance(self, v: float, delta: float, h: float) -> None:
        """The PLC emulator's hook: move the body with the wheel's mean (v, delta) over h."""
        with self._lock:
            b = self.body
            x, y, theta = b.x, b.y, b.theta
            b.advance(v, delta, h)
            # The step's mean velocity, in the body frame at the step's mean heading: exactly
            # the model's motion, whatever the wall-clock timing of the steps.
            mid = 0.5 * (theta + b.theta)
            vx, vy = (b.x - x) / h, (b.y - y) / h
            self._twist = (math.cos(mid) * vx + math.sin(mid) * vy,
                           -math.sin(mid) * vx + math.cos(mid) * vy, (b.theta - theta) / h)
            self._body_ns += round(h * 1e9)

    def true_pose(self) -> Pose2D:
        """The pose of O_b now."""
        with self._lock:
            return Pose2D(self.body.x, self.body.y, self.body.theta)

    def measure(self) -> tuple[float, float, float]:
        """What the NAV200 sees: the true pose with the noise of Section 5.1."""
        x, y, theta = self.true_pose()
        return self._noise.apply(x, y, theta) if self.p['noise'] else (x, y, theta)

    # --- direct mode -------------------------------------------------------------------

    def _start_direct(self) -> None:
        p = self.p
        self._sim_ns = 0
        self._command = (0.0, 0.0)
        self._command_ns = -10**18
        self._clock_pub = self.create_publisher(Clock, '/clock', 10)
        self._pose_pub = self.create_publisher(PoseStamped, 'pose', topic_qos.MEASUREMENT)
        self._feedback_pub = self.create_publisher(JointState, 'drive_feedback',
                                                   topic_qos.MEASUREMENT)
        self.create_subscription(JointState, 'drive_command', self._on_command,
                                 topic_qos.COMMAND)
        self._pose_every = max(1, round(self.plant.inner_rate / p['pose_rate']))
        self._steps = 0
        wall_period = self.plant.inner_period / p['time_scale']
        self._thread = threading.Thread(target=self._run_direct, args=(wall_period,),
                                        daemon=True)
        self._running = True
        self._thread.start()
        self.get_logger().info(
            f"direct mode at {p['time_scale']}x real time; truck at "
            f"({p['start.x']}, {p['start.y']}, {p['start.theta']})")

    def _on_command(self, msg: JointState) -> None:
        try:
            self._command = read_drive_command(self._joints, msg)
        except JointStateRefused as exc:
            self.get_logger().warning(f'drive_command refused: {exc}', once=True)
            return
        self._command_ns = self._sim_ns

    def _run_direct(self, wall_period: float) -> None:
        step_ns = round(self.plant.inner_period * 1e9)
        next_wall = time.monotonic()
        while self._running:
            fresh = self._sim_ns - self._command_ns <= self.p['command_timeout'] * 1e9
            v_d, delta_d = self._command if fresh else (0.0, self._command[1])
            v, delta = self.actuators.step(v_d, delta_d)
            self._advance(v, delta, self.plant.inner_period)
            self._sim_ns += step_ns
            self._steps += 1
            self._clock_pub.publish(Clock(clock=Time(nanoseconds=self._sim_ns).to_msg()))
            if self._steps % self._pose_every == 0:
                self._pose_pub.publish(self._pose_message(Pose2D(*self.measure())))
                self._publish_feedback()
            next_wall += wall_period
            time.sleep(max(0.0, next_wall - time.monotonic()))

    def _publish_feedback(self) -> None:
        self._feedback_pub.publish(drive_feedback_message(
            self._joints, self.actuators.drive_state(), self._stamp()))

    # --- both --------------------------------------------------------------------------

    def _stamp(self):
        if self.p['mode'] == 'direct':
            return Time(nanoseconds=self._sim_ns).to_msg()
        return self.get_clock().now().to_msg()

    def _pose_message(self, pose: Pose2D) -> PoseStamped:
        return pose_message(pose, 'map', self._stamp())

    def _publish_true_pose(self) -> None:
        with self._lock:
            pose = Pose2D(self.body.x, self.body.y, self.body.theta)
            twist, body_ns = self._twist, self._body_epoch_ns + self._body_ns
        self._true_pub.publish(self._pose_message(pose))
        stamped = pose_message(pose, 'map', Time(nanoseconds=body_ns).to_msg())
        odom = Odometry(header=stamped.header, child_frame_id='base_link')
        odom.pose.pose = stamped.pose
        t = odom.twist.twist
        t.linear.x, t.linear.y, t.angular.z = twist
        self._odom_pub.publish(odom)

    def _report(self) -> list[HealthReport]:
        pose = self.true_pose()
        values: dict[str, object] = {'mode': self.p['mode'], 'x': pose.x, 'y': pose.y,
                                     'theta': pose.theta, 'v': self.actuators.v,
                                     'delta': self.actuators.delta}
        if self.plc is not None:
            values.update({f'plc_{k}': v for k, v in self.plc.counters().items()})
            values['plc_state'] = self.plc.state.name
        if self.nav200 is not None:
            values['nav200_requests'] = sum(self.nav200.requests.values())
        return [HealthReport('simulated truck', OK, 'running',
                                   hardware_id='plant_simulator', values=values)]

    def close(self) -> None:
        """Stop the emulators (the ptys and symlinks go) or the direct-mode loop."""
        if self.p['mode'] == 'direct':
            self._running = False
            self._thread.join(timeout=2.0)
        for emulator in (self.nav200, self.plc):
            if emulator is not None:
                emulator.stop()


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run forklift_nav plant_simulator`."""
    return run_node(PlantSimulator, args, PlantSimulator.close, name='plant_simulator')


if __name__ == '__main__':
    raise SystemExit(main())
