"""``vss param get|set|list NODE [NAME VALUE]``: live tuning through rclpy's parameter client.

There is no ``ros2 param`` in the venv; this talks to the node's standard parameter services,
so it works against any ROS 2 node. ``set`` prints the node's reason when it refuses.
"""
from __future__ import annotations

import sys

import yaml


def parse_value(text: str):
    """A parameter value from its command-line text, as YAML reads it (1.0, true, 'a')."""
    return yaml.safe_load(text)


def run_param(args) -> int:
    from vss_ros.apps.graph import localhost_env
    localhost_env()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('vss_param', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        client = AsyncParameterClient(node, args.node)
        if not client.wait_for_services(timeout_sec=args.timeout):
            print(f'vss param: error: node {args.node} did not answer within {args.timeout:g} s '
                  '(is it running, in this ROS_DOMAIN_ID?)', file=sys.stderr)
            return 2

        def call(future):
            executor.spin_until_future_complete(future, timeout_sec=args.timeout)
            if not future.done():
                raise TimeoutError(f'{args.node} did not answer')
            return future.result()

        if args.action == 'list':
            names = call(client.list_parameters()).result.names
            for name in sorted(names):
                print(name)
            return 0
        if not args.name:
            print('vss param: error: give the parameter NAME', file=sys.stderr)
            return 2
        if args.action == 'get':
            values = call(client.get_parameters([args.name])).values
            if not values or values[0].type == 0:
                print(f'vss param: error: {args.node} has no parameter {args.name}',
                      file=sys.stderr)
                return 2
            print(Parameter.from_parameter_msg(
                _as_msg(args.name, values[0])).value)
            return 0
        if args.value is None:
            print('vss param: error: give the VALUE to set', file=sys.stderr)
            return 2
        value = parse_value(args.value)
        result = call(client.set_parameters([Parameter(args.name, value=value)])).results[0]
        if result.successful:
            print(f'set {args.node} {args.name} = {value!r}')
            return 0
        print(f'vss param: refused by {args.node}: {result.reason}', file=sys.stderr)
        return 1
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _as_msg(name, value):
    from rcl_interfaces.msg import Parameter as ParameterMsg
    return ParameterMsg(name=name, value=value)
