"""Launch the graph on the simulated plant (full ROS 2 installs: ros2 launch vss_ros ...).

Every node gets the rig file; the estimator also its tuning file. Swap plant_sim for the
serial bridge to run against the rig.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description():
    share = get_package_share_directory('vss_ros')
    rig = LaunchConfiguration('rig')
    estimator = LaunchConfiguration('estimator_params')
    common = [{'rig_file': rig}]

    def node(executable, extra=()):
        return Node(package='vss_ros', executable=executable, namespace='vsa',
                    parameters=[*common, *extra], output='screen')

    return LaunchDescription([
        DeclareLaunchArgument('rig', default_value=os.path.join(share, 'config', 'vsaut2.yaml')),
        DeclareLaunchArgument('estimator_params',
                              default_value=os.path.join(share, 'config', 'estimator.yaml')),
        node('plant_sim'),
        node('controller'),
        node('svf', [estimator]),
        node('estimator', [estimator]),
        node('recorder'),
    ])
