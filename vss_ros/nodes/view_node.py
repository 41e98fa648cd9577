"""view: the live graph in Foxglove, over a WebSocket server on 127.0.0.1 (Foxglove SDK).

Forwards ``estimate``, ``joint_states``, ``command`` and ``/diagnostics`` as they are on the
graph (CDR bytes, ``ros2msg`` schemas): the same topics, types and names a recorded bag has,
so one layout (``config/foxglove_layout.json``) shows a live run and a recording alike. Beside
them two JSON channels for clients without scripts:

- ``/vsa/view/estimate``: header.stamp (the estimate's, sec / nsec); kw [N/m], dw [N s/m],
  wall_rest [rad] with their 95 % bands (mean -+ ``Z95`` posterior standard deviations,
  docs/estimator.md); r, q1, q2 (the estimate's); contact (the estimator's last
  diagnostics, 1 Hz).
- ``/vsa/view/diagnostics``: the bridge's and the estimator's last status (level, message,
  key values), one object per status name.

``ros2 run vss_ros view --ros-args -r __ns:=/vsa [-p port:=8765]``, then Foxglove (desktop
app or browser): Open connection -> Foxglove WebSocket -> ``ws://127.0.0.1:8765``. The server
listens on the loopback address only, never another; ``port: 0`` picks a free port (logged).
Nothing is serialised for a channel nobody subscribes to.
"""
from __future__ import annotations

import math
import struct
import time

from diagnostic_msgs.msg import DiagnosticArray
import foxglove
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from vss_ros.estimator import Z95
from vss_ros.nodes.common import integer, PIPELINE_QOS, spin_node
from vss_ros.nodes.joint_state_cdr import JointStateDecoder

HOST = '127.0.0.1'      # the only address the view listens on
# graph topic -> message type (forwarded as CDR, the channel named as the topic)
FORWARDED = {'estimate': 'sensor_msgs/msg/JointState',
             'joint_states': 'sensor_msgs/msg/JointState',
             'command': 'sensor_msgs/msg/JointState',
             '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}
BANDED = ('kw', 'dw', 'wall_rest')
# the diagnostics shown in /vsa/view/diagnostics: status names ending so
SHOWN = ('bridge: link', 'estimator: inputs', 'plant_sim: plant')
SHOWN_STATES = ('r', 'q1', 'q2', *BANDED)
STAMP = struct.Struct('<iI')      # a CDR JointState's header.stamp, after the 4-byte header


def ros2msg_schema(msg_type: str) -> foxglove.Schema:
    """The ``ros2msg`` definition of ``msg_type`` with its dependencies (as a bag has it)."""
    from vss_ros.bag import TYPESTORE
    text = TYPESTORE.generate_msgdef(msg_type, ros_version=2)[0]
    return foxglove.Schema(name=msg_type, encoding='ros2msg', data=text.encode())


def _number(text: str) -> float | str | bool:
    if text in ('True', 'False'):
        return text == 'True'
    try:
        return float(text)
    except ValueError:
        return text


class ViewNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('view', namespace=kwargs.pop('namespace', '/vsa'), **kwargs)
        port = self.declare_parameter(
            'port', 8765, integer(f'WebSocket port on {HOST} (0: any free port)', 0,
                                  65535)).value
        self.fox = foxglove.Context()
        self.channels = {}
        for topic, msg_type in FORWARDED.items():
            name = self.resolve_topic_name(topic)
            self.channels[topic] = foxglove.Channel(
                name, schema=ros2msg_schema(msg_type), message_encoding='cdr',
                context=self.fox)
        ns = self.get_namespace().rstrip('/')
        self.view_estimate = foxglove.Channel(f'{ns}/view/estimate', context=self.fox)
        self.view_diag = foxglove.Channel(f'{ns}/view/diagnostics', context=self.fox)
        self.read_mean = JointStateDecoder(SHOWN_STATES, 'position')
        self.read_var = JointStateDecoder(SHOWN_STATES, 'effort')
        self.contact = False
        self.status: dict[str, dict] = {}
        try:
            self.server = foxglove.start_server(name='vss_ros', host=HOST, port=port,
                                                context=self.fox)
        except RuntimeError as exc:
            raise SystemExit(f'view: cannot serve on {HOST}:{port}: {exc}; choose another '
                             'port (-p port:=8766) or stop what holds it') from None
        self.port = self.server.port
        self.get_logger().info(f'Foxglove view on ws://{HOST}:{self.port}')
        for topic, msg_type in FORWARDED.items():
            cls = DiagnosticArray if msg_type.startswith('diagnostic') else JointState
            qos = 50 if cls is DiagnosticArray else PIPELINE_QOS
            self.create_subscription(cls, topic, self._forwarder(topic), qos, raw=True)

    def _forwarder(self, topic: str):
        channel = self.channels[topic]
        extra = {'estimate': self._estimate, '/diagnostics': self._diagnostics}.get(topic)

        def forward(data: bytes) -> None:
            now = time.time_ns()
            if channel.has_sinks():
                channel.log(data, log_time=now)
            if extra is not None:
                extra(data, now)
        return forward

    def _estimate(self, data: bytes, now: int) -> None:
        if not self.view_estimate.has_sinks():
            return
        try:
            _t, x = self.read_mean(data)
            _t, var = self.read_var(data)
        except ValueError as exc:
            self.get_logger().warn(f'estimate unusable: {exc}', throttle_duration_sec=2.0)
            return
        sec, nsec = STAMP.unpack_from(data, 4)
        out = {'header': {'stamp': {'sec': sec, 'nsec': nsec}}, 'contact': self.contact}
        for i, name in enumerate(SHOWN_STATES):
            out[name] = float(x[i])
            if name in BANDED:
                half = Z95 * math.sqrt(max(float(var[i]), 0.0))
                out[f'{name}_low'] = float(x[i]) - half
                out[f'{name}_high'] = float(x[i]) + half
        self.view_estimate.log(out, log_time=now)

    def _diagnostics(self, data: bytes, now: int) -> None:
        msg = deserialize_message(data, DiagnosticArray)
        changed = False
        for st in msg.status:
            if not st.name.endswith(SHOWN):
                continue
            values = {kv.key: _number(kv.value) for kv in st.values}
            if st.name.endswith('estimator: inputs'):
                self.contact = bool(values.get('contact', False))
            self.status[st.name] = {'level': int.from_bytes(st.level, 'little')
                                    if isinstance(st.level, bytes) else int(st.level),
                                    'message': st.message, **values}
            changed = True
        if changed and self.view_diag.has_sinks():
            self.view_diag.log(self.status, log_time=now)

    def destroy_node(self):
        self.server.stop()
        return super().destroy_node()


def main(args=None) -> None:
    spin_node(ViewNode, args)


if __name__ == '__main__':
    main()
