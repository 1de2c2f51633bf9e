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


#: Share of the CPU time the host may give to its other guests (steal, /proc/stat) during a
#: wall-clock test before a missed timing bound says more about the host than about the code.
STEAL_LIMIT = 0.02


def _cpu_times():
    try:
        fields = [int(v) for v in open("/proc/stat").readline().split()[1:]]
    except (OSError, ValueError):
        return None
    return sum(fields[:8]), fields[7]


class HostSteal:
    """The host's steal share since the fixture started, and a timing check that knows it.

    ``check(ok, what)`` asserts ``ok`` unless it fails while the host gave more than
    :data:`STEAL_LIMIT` of the CPU time to others: then the test is skipped, saying so.
    On a healthy host every bound is asserted as written.
    """

    def __init__(self):
        self._start = _cpu_times()

    def share(self):
        now = _cpu_times()
        if self._start is None or now is None or now[0] == self._start[0]:
            return 0.0
        return (now[1] - self._start[1]) / (now[0] - self._start[0])

    def check(self, ok: bool, what: str):
        if ok:
            return
        steal = self.share()
        if steal > STEAL_LIMIT:
            pytest.skip(f"{what}, while the host gave {100 * steal:.1f} % of the CPU time to other guests "
                        f"(steal > {100 * STEAL_LIMIT:g} %): the wall clock says nothing about the code here")
        pytest.fail(what)


@pytest.fixture
def host_steal():
    """A :class:`HostSteal` started with the test."""
    return HostSteal()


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
