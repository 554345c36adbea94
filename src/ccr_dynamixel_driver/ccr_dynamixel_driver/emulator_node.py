"""``ccr_dynamixel_emulator_node``: the AX-12A bus emulator as a ROS node (the rehearsal graph).

It serves the emulated Protocol 1.0 bus on a pseudo-terminal behind the stable symlink ``link``
(as ``ccr_dynamixel_emulator`` does) from a child process of its own (emulator_process.py: the
SDK waits about 34 ms for a status packet, and this node's threads must not take that time),
so ``ccr_dynamixel_driver_node`` with ``port: <link>`` drives it exactly as it drives the rig's
servos. What the emulated servos do is published for the simulated plant and the recorder:

- /ccr/servo_states (sensor_msgs/JointState, ``publish_rate``): one joint per servo, named
  ``id_<servo id>``; position = the shaft angle (rad) from the servo's centre (tick 512, the
  150 degree mark), continuous (the physical shaft, not the 10-bit Present Position); velocity
  in rad/s; effort = load as a signed fraction of max torque. The simulator's ``servo_states``
  actuation source turns these angles into tendon displacements (ccr_sim/servo_coupling.py).
- /ccr/servo_goals (sensor_msgs/JointState, same rate and names): the Goal Position registers
  as angles from the centre, i.e. what the driver last wrote.
- /diagnostics every ``diagnostics_period`` s and once more when the node stops: per servo the
  torque enable, torque limit, goal and present ticks, the alarms; for the bus whether the pty
  is connected.

Fault injection (services, for fault rehearsals): ``~/disconnect`` (std_srvs/Trigger) tears the
pty down for ``disconnect_duration`` s, as an unplugged USB adapter; ``~/overload``
(std_srvs/SetBool) raises (true) or clears (false) the overload alarm of ``fault_servo_id``.
The emulator keeps its own wall-clock time (a servo does not follow /clock).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from ccr_common import node as ccr_node
from ccr_common import qos, topics
from ccr_common.diagnostics import kv
from ccr_common.params import Param, ParameterError, Schema
from ccr_common.runner import NodeProgram
from ccr_dynamixel_driver import protocol as p
from ccr_dynamixel_driver.emulator import DEFAULT_TIME_CONSTANT
from ccr_dynamixel_driver.emulator_process import EmulatorProcess

NODE_NAME = "ccr_dynamixel_emulator"
#: the servo's centre tick, the zero of the published angles
CENTRE_TICKS = 512

SCHEMA = Schema(NODE_NAME, [
    Param("link", "string", "/tmp/ccr_ttyDXL",
          "path of the port symlink the driver opens (its `port` parameter)"),
    Param("ids", "integer_array", [1, 2, 3], "emulated servo ids (the driver's ids)", minimum=0,
          maximum=p.MAX_SERVO_ID),
    Param("position", "integer", CENTRE_TICKS, "initial position of every servo, ticks",
          minimum=0, maximum=p.TICKS_MAX),
    Param("time_constant", "double", DEFAULT_TIME_CONSTANT,
          "s, first-order lag of the emulated position loop", positive=True, maximum=10.0),
    Param("publish_rate", "double", 50.0, "Hz of /ccr/servo_states and /ccr/servo_goals",
          positive=True, maximum=1000.0),
    Param("diagnostics_period", "double", 0.5, "s of wall time between /diagnostics",
          positive=True),
    Param("disconnect_duration", "double", 2.0, "s the port stays gone after ~/disconnect",
          positive=True, dynamic=True),
    Param("fault_servo_id", "integer", 1, "the servo ~/overload acts on", minimum=0,
          maximum=p.MAX_SERVO_ID, dynamic=True),
])


def joint_name(servo_id: int) -> str:
    return f"id_{servo_id}"


def centre_angle(ticks: float) -> float:
    """Shaft angle (rad) from the centre tick."""
    return p.ticks_to_rad(ticks - CENTRE_TICKS)


class EmulatorNode(Node):
    def __init__(self, **options: Any) -> None:
        """``options``: rclpy Node options (ccr_container gives each node its own cli_args)."""
        super().__init__(NODE_NAME, **options)
        v = ccr_node.declare(self, SCHEMA)
        ids = list(v["ids"])
        if not ids or len(set(ids)) != len(ids):
            raise ParameterError("ids", f"expected distinct servo ids, got {ids}")
        if not v["link"]:
            raise ParameterError("link", "expected a non-empty path")
        self.ids = ids
        self.emu = EmulatorProcess(ids=ids, link_path=v["link"],
                                 positions={i: v["position"] for i in ids},
                                 time_constant=v["time_constant"])
        self._states_pub = self.create_publisher(JointState, topics.SERVO_STATES,
                                                 qos.sensor_publisher())
        self._goals_pub = self.create_publisher(JointState, topics.SERVO_GOALS,
                                                qos.sensor_publisher())
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.reliable())
        self.create_service(Trigger, "~/disconnect", self._on_disconnect)
        self.create_service(SetBool, "~/overload", self._on_overload)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / v["publish_rate"], self._on_publish, clock=steady)
        self.create_timer(v["diagnostics_period"], self._on_diagnostics, clock=steady)

    # ------------------------------------------------------------------ run_node hooks
    def on_start(self) -> None:
        self.emu.start()
        self.get_logger().info(f"AX-12A bus emulator: ids {self.ids} on {self.emu.port}")

    def on_close(self, _signum: int | None) -> None:
        # the driver stops first (reverse start order): this is the state it left the servos in
        torque = {i: int(v["torque_enable"]) for i, v in self.emu.snapshot().items()}
        print(f"{NODE_NAME}: torque_enable at exit {torque}", file=sys.stderr, flush=True)
        self._on_diagnostics()
        self.emu.close()

    # ------------------------------------------------------------------ publishing
    def _on_publish(self) -> None:
        stamp = self.get_clock().now().to_msg()
        states, goals = JointState(), JointState()
        states.header.stamp = goals.header.stamp = stamp
        for i, v in self.emu.snapshot().items():
            name = joint_name(i)
            states.name.append(name)
            goals.name.append(name)
            states.position.append(centre_angle(float(v["position"])))
            states.velocity.append(float(v["velocity"]) * p.RAD_PER_TICK)
            states.effort.append(float(v["load"]))
            goals.position.append(centre_angle(float(v["goal_position"])))
        self._states_pub.publish(states)
        self._goals_pub.publish(goals)

    def _on_diagnostics(self) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        me = self.get_fully_qualified_name()  # tells rigs apart on the global /diagnostics
        bus = DiagnosticStatus(name=f"{me}: bus", hardware_id=self.emu.port)
        connected = self.emu.is_connected()
        bus.level = DiagnosticStatus.OK if connected else DiagnosticStatus.WARN
        bus.message = "connected" if connected else "disconnected (fault injection)"
        bus.values = [kv("connected", connected),
                      *(kv(k, n) for k, n in sorted(self.emu.get_stats().items()))]
        arr.status.append(bus)
        for i, v in self.emu.snapshot().items():
            alarms = p.decode_error_bits(int(v["alarms"]))
            st = DiagnosticStatus(name=f"{me}: id {i}",
                                  hardware_id=f"emulated AX-12A id {i} on {self.emu.port}")
            st.values = [kv(k, v[k]) for k in ("torque_enable", "torque_limit",
                                                 "goal_position", "present_position",
                                                 "goal_writes", "pings")]
            st.values.append(kv("alarms", ",".join(alarms) or "none"))
            st.level = DiagnosticStatus.ERROR if alarms else DiagnosticStatus.OK
            st.message = f"alarm {', '.join(alarms)}" if alarms else "ok"
            arr.status.append(st)
        self._diag_pub.publish(arr)

    # ------------------------------------------------------------------ fault injection
    def _on_disconnect(self, _req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        duration = float(self.get_parameter("disconnect_duration").value)
        self.emu.disconnect(duration)
        res.success = True
        res.message = f"port {self.emu.port} gone for {duration:g} s"
        self.get_logger().warning(res.message)
        return res

    def _on_overload(self, req: SetBool.Request, res: SetBool.Response) -> SetBool.Response:
        servo_id = int(self.get_parameter("fault_servo_id").value)
        if servo_id not in self.ids:
            res.success = False
            res.message = f"fault_servo_id {servo_id} is not one of the ids {self.ids}"
            return res
        self.emu.inject_overload(servo_id, bool(req.data))
        res.success = True
        res.message = f"overload alarm on id {servo_id} {'raised' if req.data else 'cleared'}"
        self.get_logger().warning(res.message)
        return res


#: the executable (main) and a ccr_container's way to run this node
PROGRAM = NodeProgram("ccr_dynamixel_emulator_node", EmulatorNode, config_errors=(OSError,))


def main(argv: Sequence[str] | None = None) -> int:
    return PROGRAM.main(argv)


if __name__ == "__main__":
    sys.exit(main())

