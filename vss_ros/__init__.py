"""vss_ros: a variable stiffness actuator used as a variable stiffness sensor.

The modules at this level are the ROS-free core (numpy, scipy, numba); ``vss_ros.nodes``
holds the thin rclpy wrappers.
"""
from vss_ros.kernel_cache import drop_stale_kernels

__version__ = '0.1.0'

drop_stale_kernels()     # before any compiled kernel loads (kernel_cache says why)
