"""recorder: record topics to a rosbag2 (MCAP) with ``rosbags``; there is no ``ros2 bag`` here.

The bag survives the recorder being killed: its chunks and ``metadata.yaml`` are flushed
every ``FLUSH_EVERY`` s (``vss_ros.bag.BagWriter``); ``vss replay`` reads such a bag and
``vss bag repair`` completes it.

Subscriptions are raw (serialized CDR is written as received, no deserialisation), created
as soon as a topic of ``topics`` appears in the graph with its type. The bag's log time is
the receive time; messages keep their own header stamps. The rig is stored in the bag's
metadata, so ``vss replay`` can tell a bag from another rig.
"""
from __future__ import annotations

from pathlib import Path

from rclpy.node import Node
from rclpy.qos import QoSProfile

from vss_ros.bag import BagWriter, FLUSH_EVERY, TYPESTORE
from vss_ros.nodes.common import declare_rig, PIPELINE_QOS, spin_node

DEFAULT_TOPICS = ['/vsa/joint_states', '/vsa/command', '/vsa/ground_truth', '/vsa/svf',
                  '/vsa/estimate', '/diagnostics']


class RecorderNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('recorder', namespace=kwargs.pop('namespace', '/vsa'), **kwargs)
        self.rig = declare_rig(self)
        out = self.declare_parameter('output', 'vsa_recording').value
        self.topics = list(self.declare_parameter('topics', DEFAULT_TOPICS).value)
        self.path = Path(out)
        # flushed every FLUSH_EVERY s: a killed recorder leaves a bag readable up to then
        self.writer = BagWriter(self.path, self.rig, {'source': 'vss_ros recorder'},
                                flush_every=FLUSH_EVERY)
        self.subs = {}
        self.counts: dict[str, int] = {}
        self.closed = False
        self.create_timer(0.1, self._discover)
        self.create_timer(FLUSH_EVERY, self._flush)
        self._discover()
        self.get_logger().info(f'recording {self.topics} to {self.path}')

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic not in self.topics or topic in self.subs:
                continue
            msgtype = types[0]
            if msgtype not in TYPESTORE.types:
                self.get_logger().warn(f'{topic}: type {msgtype} unknown to rosbags; skipped')
                self.subs[topic] = None
                continue
            qos = PIPELINE_QOS if topic != '/diagnostics' else QoSProfile(depth=10)
            cls = _message_class(msgtype)
            self.subs[topic] = self.create_subscription(
                cls, topic, lambda data, t=topic, m=msgtype: self._write(t, m, data), qos,
                raw=True)
            self.counts[topic] = 0

    def discover_until(self, executor, timeout: float) -> None:
        """Spin ``executor`` until every listed topic is subscribed or ``timeout`` s pass."""
        import time
        end = time.monotonic() + timeout
        while time.monotonic() < end and len(self.subs) < len(self.topics):
            self._discover()
            executor.spin_once(timeout_sec=0.05)

    def _flush(self) -> None:
        if not self.closed:
            self.writer.flush()

    def _write(self, topic: str, msgtype: str, data: bytes) -> None:
        if self.closed:
            return
        self.writer.write_raw(topic, msgtype, self.get_clock().now().nanoseconds, data)
        self.counts[topic] += 1

    def close(self) -> Path:
        """Finish the bag (also done by destroy_node)."""
        if not self.closed:
            self.closed = True
            self.writer.close()
        return self.path

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def _message_class(msgtype: str):
    pkg, _, name = msgtype.split('/')
    module = __import__(f'{pkg}.msg', fromlist=[name])
    return getattr(module, name)


def main(args=None) -> None:
    spin_node(RecorderNode, args)


if __name__ == '__main__':
    main()
