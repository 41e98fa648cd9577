"""What every node shares: the rig parameters, parameter descriptors, the main() pattern."""
from __future__ import annotations

from dataclasses import fields
import gc
import os

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from vss_ros.rig import DEFAULT_RIG, load_rig, Rig, rig_from_parameters, RigError

# The estimation pipeline (joint_states, command, svf, estimate): reliable, 200 deep (1 s at
# the rig rate). Best-effort sensor-data QoS (depth 5) dropped samples whenever a publisher
# caught up after a late timer, and a dropped sample costs the estimator a predict-only step.
PIPELINE_QOS = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST)


def declare_rig(node: Node) -> Rig:
    """Declare ``rig_file`` and the read-only ``rig.*`` parameters; return the rig.

    The rig comes from ``rig_file`` (default: the bundled one); ``rig.*`` values given at
    launch (``--params-file myrig.yaml``) override it, so a rig file passed either way works.
    """
    path = node.declare_parameter(
        'rig_file', str(DEFAULT_RIG),
        ParameterDescriptor(description='rig file (ROS 2 parameter file with rig.* keys)',
                            read_only=True)).value
    base = load_rig(path)
    values = {}
    for f in fields(Rig):
        default = getattr(base, f.name)
        desc = ParameterDescriptor(description=f'rig parameter {f.name} (docs/model.md §1.6)',
                                   read_only=True)
        if f.name == 'output_encoder_bits':
            value = node.declare_parameter(f'rig.{f.name}', int(default), desc).value
        elif f.name == 'name':
            value = node.declare_parameter(f'rig.{f.name}', str(default), desc).value
        else:
            value = node.declare_parameter(f'rig.{f.name}', float(default), desc).value
        values[f'rig.{f.name}'] = value
    try:
        return rig_from_parameters(values)
    except RigError as exc:
        raise SystemExit(f'{node.get_name()}: bad rig parameters: {exc}') from None


def double(description: str, unit: str, low: float, high: float,
           read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE, description=f'{description} [{unit}]',
        floating_point_range=[FloatingPointRange(from_value=float(low), to_value=float(high))],
        read_only=read_only)


def integer(description: str, low: int, high: int) -> ParameterDescriptor:
    return ParameterDescriptor(type=ParameterType.PARAMETER_INTEGER, description=description,
                               integer_range=[IntegerRange(from_value=low, to_value=high,
                                                           step=1)])


def boolean(description: str) -> ParameterDescriptor:
    return ParameterDescriptor(type=ParameterType.PARAMETER_BOOL, description=description)


def string(description: str) -> ParameterDescriptor:
    return ParameterDescriptor(type=ParameterType.PARAMETER_STRING, description=description)


def refuse(reason: str) -> SetParametersResult:
    return SetParametersResult(successful=False, reason=reason)


def accept() -> SetParametersResult:
    return SetParametersResult(successful=True)


def read_or_warn(node: Node, reader, msg, topic: str):
    """``reader(msg)``, or None with a throttled WARN saying why the message was unusable."""
    try:
        return reader(msg)
    except ValueError as exc:
        node.get_logger().warn(f'{topic} unusable: {exc}', throttle_duration_sec=2.0)
        return None


def make_executor(context=None):
    """The executor every node process spins: rclpy's EventsExecutor unless
    ``VSS_EXECUTOR=single``.

    Measured on this 2-core machine (a 1 kHz JointState chain of 3 relay processes): a relay
    costs 33 % CPU under the SingleThreadedExecutor and 19 % under the EventsExecutor, the
    end-to-end p99 falls from 22.9 to 2.2 ms. It is spun with ``spin_once`` in a loop:
    its ``spin()`` did not return on shutdown here.
    """
    if os.environ.get('VSS_EXECUTOR', 'events') == 'single':
        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


def spin_until_shutdown(executor, context=None) -> None:
    context = context or rclpy.get_default_context()
    while context.ok():
        executor.spin_once(timeout_sec=0.1)


def spin_node(node_class, args=None, **kwargs) -> None:
    """The ros2/demos main(): init, construct, spin, clean up whatever happens."""
    spin_nodes([node_class], args, **kwargs)


def spin_nodes(node_classes, args=None, **kwargs) -> None:
    """Construct the nodes in one process and spin them on one executor until shutdown.

    The garbage collector's generations are frozen after construction (``gc.freeze``): the
    objects made at start-up are never scanned again, which shortens the collections that
    otherwise land in the sample-to-estimate latency's tail.
    """
    try:
        # the compiled kernels first, while SIGTERM still ends the process at once
        for node_class in node_classes:
            if hasattr(node_class, 'load_kernels'):
                node_class.load_kernels()
    except KeyboardInterrupt:
        return
    rclpy.init(args=args)
    nodes = []
    try:
        executor = make_executor()
        for node_class in node_classes:
            nodes.append(node_class(**kwargs))
            executor.add_node(nodes[-1])
        gc.collect()
        gc.freeze()
        spin_until_shutdown(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # a callback caught mid-flight by a shutdown (SIGTERM) fails on the dead context
        if rclpy.ok():
            raise
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
