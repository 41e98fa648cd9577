"""composed: the live graph's nodes in one process, for the lowest latency.

``ros2 run vss_ros composed [--source plant|bridge] --ros-args -r __ns:=/vsa
-p rig_file:=RIG [--params-file nodes.yaml]``

The same node classes, topics and parameters as when each runs in its own process
(``plant_sim`` or ``bridge``, ``controller``, ``svf``, ``estimator``), spun by one rclpy
EventsExecutor. A message between them skips the inter-process wake-ups (about 100 us of
CPU per hop here), which at 1 kHz is most of what the sample-to-estimate latency is made of
(README, the live graph). ``-p name:=value`` sets a parameter on every node that declares it;
a parameter file's ``/vsa/plant_sim:`` section (``--params-file``) on that node only.
"""
from __future__ import annotations

import argparse
import sys

from rclpy.utilities import remove_ros_args

from vss_ros.nodes.common import spin_nodes


def node_classes(source: str) -> list:
    from vss_ros.nodes.controller_node import ControllerNode
    from vss_ros.nodes.estimator_node import EstimatorNode
    from vss_ros.nodes.svf_node import SvfNode
    if source == 'bridge':
        from vss_ros.nodes.bridge_node import BridgeNode as Source
    else:
        from vss_ros_sim.plant_sim_node import PlantSimNode as Source
    # the source last: the bridge homes the device as soon as it is made, and the others'
    # construction must not hold the interpreter past the device's 80 ms watchdog
    return [ControllerNode, SvfNode, EstimatorNode, Source]


def main(args=None) -> None:
    argv = sys.argv if args is None else args
    ap = argparse.ArgumentParser(prog='composed', description=__doc__.split('\n')[0])
    ap.add_argument('--source', choices=('plant', 'bridge'), default='plant',
                    help='plant_sim (simulated rig) or bridge (serial port, rig hardware)')
    opts = ap.parse_args(remove_ros_args(argv)[1:])
    spin_nodes(node_classes(opts.source), argv)


if __name__ == '__main__':
    main()
