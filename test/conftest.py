"""Test setup: DDS stays on this machine (SPEC 6) with a domain of its own per run."""
import os
import random

# Set before rclpy is imported anywhere: discovery on loopback only, private domain.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random(os.getpid()).randint(1, 100)))
os.environ.pop('ROS_STATIC_PEERS', None)
