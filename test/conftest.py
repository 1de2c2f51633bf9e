"""Test configuration shared by every test module.

Every process that may start rclpy keeps DDS discovery on localhost, and each
pytest session leases a ROS domain of its own (an advisory lock that other
crane-twin runs and pytest sessions on this host respect), so that parallel
runs never cross. Child processes started by tests inherit both settings.
"""
import os

import pytest

from crane_twin.model.parameters import load_parameters
from crane_twin.study.domains import lease_domain

pytest_plugins = ("_kinds",)  # the ros / process markers, set from what each test does

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")

# Held until the pytest process exits; the kernel drops the lock if it dies.
_SESSION_DOMAIN = lease_domain(base=40)
os.environ["ROS_DOMAIN_ID"] = str(_SESSION_DOMAIN.__enter__())


@pytest.fixture(scope="session")
def params():
    """The package's config/crane.yaml, loaded once (CraneParameters is frozen, so sharing is safe)."""
    return load_parameters()


@pytest.fixture(scope="module")
def context():
    """An rclpy context of the test module's own (rclpy is loaded by the tests that use it only)."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)
