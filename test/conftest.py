"""Test setup: DDS stays on this machine with a domain of its own per run; the
``vss`` command as a user runs it."""
import itertools
import os
from pathlib import Path
import random
import subprocess
import sys

import pytest

# Set before rclpy is imported anywhere: discovery on loopback only, private domain.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random(os.getpid()).randint(1, 100)))
os.environ.pop('ROS_STATIC_PEERS', None)

ROOT = Path(__file__).resolve().parent.parent


def vss(*args, check=True):
    """Run ``vss ARGS`` in a subprocess from this checkout; ``check``: exit status 0."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, '-m', 'vss_ros.apps.cli', *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=300)
    if check:
        assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc


# The kinds of test (pytest.ini's markers; README, Running the tests). A module says its kind
# with ``pytestmark``; those listed here, which do not import pytest, are marked by name.
KINDS = ('ros', 'device', 'accuracy')
MODULE_KINDS = {'test_reference_plant.py': ('accuracy',)}


# A domain of its own for every ROS test, in turn from the run's: on loopback Fast DDS sends
# its discovery to the first few participant ports of a domain, so participants left over by
# an earlier test (a failed one's) take those ports and two new processes no longer find each
# other. Domains 1..101 are the ones whose ports stay below the ephemeral range.
DOMAINS = 101
_domains = itertools.count(int(os.environ['ROS_DOMAIN_ID']))


@pytest.fixture(autouse=True)
def ros_domain(request):
    """``ROS_DOMAIN_ID`` for a test marked ros or device (its processes inherit it)."""
    if not any(request.node.get_closest_marker(k) for k in ('ros', 'device')):
        yield None
        return
    before = os.environ['ROS_DOMAIN_ID']
    domain = str(1 + next(_domains) % DOMAINS)
    os.environ['ROS_DOMAIN_ID'] = domain
    try:
        yield int(domain)
    finally:
        os.environ['ROS_DOMAIN_ID'] = before


@pytest.hookimpl(tryfirst=True)   # before ``-m`` selects
def pytest_collection_modifyitems(items):
    """Mark the modules of ``MODULE_KINDS``; every test of none of ``KINDS`` is ``unit``."""
    for item in items:
        for kind in MODULE_KINDS.get(item.path.name, ()):
            item.add_marker(kind)
        if not any(item.get_closest_marker(kind) for kind in KINDS):
            item.add_marker('unit')
