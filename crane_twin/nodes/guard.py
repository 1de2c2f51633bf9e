"""One twin per ROS domain: a node stops at once when another run shares its topics.

Why: two twins on one ``ROS_DOMAIN_ID`` see each other's topics. Their
recorders record both streams (stamps that go back and forth), their
simulators take the other run's trajectory and progress, and both end up
stalling. Nothing in DDS prevents it, so every node checks, from its start:

- **Run claims.** A node started by ``crane-twin run`` has a ``run_id``
  (``run-<start time ns>-<pid>``, :func:`new_run_id`) and publishes a claim (its run id,
  node and pid, JSON in ``std_msgs/String``, latched) on the hidden topic
  ``/crane/_run``, where it also listens. A claim with another run id means
  two runs share the domain: the nodes of the *younger* run (the later run
  id) stop at once with an error naming the other run; the older run's
  nodes go on, so the run that was there first finishes clean.
- **A second publisher on a topic the node owns** (the simulator's
  streams, the comfort node's outputs, the trajectory, a progress topic)
  that no claim explains within :data:`GRACE_S` (a node started by hand,
  another program): the node stops, naming the topic and the publishers.
- **Settling.** :attr:`DomainGuard.ready` turns true ``settle_s`` (default
  :data:`SETTLE_S`) after the node was created (discovery and the latched
  claims arrive within it); the nodes hold their first message on a shared
  topic (the trajectory, the first progress announcement) until then, so a
  younger run stops before anything of it reaches the older one. Where no
  other run can be on the domain there is nothing to wait for: ``crane-twin
  run`` passes ``settle_s: 0`` when it leased its domain exclusively
  (:func:`crane_twin.study.domains.lease_domain`; a run on a domain chosen
  by hand holds it shared, :func:`crane_twin.study.domains.share_domain`,
  so no lease is granted beside it, and discovery is limited to this host).
  The hold was 1.5 s of every run's start-up, most of it.

A node without a ``run_id`` (``ros2 run``, a test) publishes no claim and
ignores claims; the second-publisher check still applies.
"""
from __future__ import annotations

import json
import os
import socket
import time

from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from crane_twin.errors import CraneTwinError
from crane_twin.nodes.qos import LATCHED_QOS
from crane_twin.nodes.runid import new_run_id, run_order

__all__ = ["CLAIM_TOPIC", "DomainConflict", "DomainGuard", "SETTLE_S", "GRACE_S", "run_order", "declare_guard",
           "new_run_id"]

#: Hidden topic of the run claims.
CLAIM_TOPIC = "/crane/_run"
#: Wall time after creation before a node publishes on a shared topic [s].
SETTLE_S = 1.5
#: How long a second publisher on an owned topic may stay unexplained [s of wall time].
GRACE_S = 2.0
#: The claims subscription: every publisher's latched claim kept. With depth 1 (the
#: publishers' own), a process of several nodes took only the claim that came last: every
#: node of two runs started together heard the younger run's recorder alone, so the younger
#: run never heard the older one and both went on (test_run_safety, two runs on one domain).
CLAIMS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Check period of the owned topics [s of wall time] (each executor wake-up costs ~0.5 ms
#: per node the process holds; GRACE_S is two periods).
CHECK_S = 1.0


class DomainConflict(CraneTwinError):
    """Another twin (or another publisher of our topics) shares this node's ROS domain."""


def _domain() -> str:
    return os.environ.get("ROS_DOMAIN_ID") or "0"


def declare_guard(node, params, owned):
    """Declare the node's ``run_id`` and ``settle_s`` parameters on ``params`` (a ParameterSet); its guard."""
    run_id = params.declare("run_id", "", "identity of the crane-twin run this node belongs to (set by "
                            "crane-twin run: run-<start ns>-<pid>); on a domain shared with another run the "
                            "younger run's nodes stop; empty: no run claim (the second-publisher check stays)")
    settle_s = params.declare("settle_s", SETTLE_S, "wall time after start before the node publishes on a "
                              "shared topic, for another run's claims to arrive [s]; 0 where no other run can "
                              "be on the domain (crane-twin run on a leased domain)", float_range=(0.0, 60.0))
    return DomainGuard(node, run_id, owned, settle_s)


class DomainGuard:
    """The checks of the module docstring for one node.

    Parameters
    ----------
    node : rclpy.node.Node
    run_id : str
        The node's run (``""``: no claims).
    owned : sequence of str
        Topics this node publishes and nobody else may.
    settle_s : float
        Wall time after creation before :attr:`ready` [s].
    """

    def __init__(self, node, run_id, owned, settle_s=SETTLE_S):
        self.node = node
        self.run_id = run_id
        self.owned = tuple(owned)
        self.settle_s = float(settle_s)
        self._created = time.monotonic()
        self._crowded_since = {}
        self._younger_seen = None  # monotonic time a claim of a younger run was last seen
        if run_id:
            self._claim_pub = node.create_publisher(String, CLAIM_TOPIC, LATCHED_QOS)
            node.create_subscription(String, CLAIM_TOPIC, self._on_claim, CLAIMS_QOS)
            self._claim_pub.publish(String(data=json.dumps({
                "run_id": run_id, "node": node.get_fully_qualified_name(), "pid": os.getpid(),
                "host": socket.gethostname()})))
        node.create_timer(CHECK_S, self.check, clock=RosClock(clock_type=ClockType.STEADY_TIME))

    @property
    def ready(self) -> bool:
        """Past the settling time: claims of an older run would have arrived."""
        return time.monotonic() - self._created >= self.settle_s

    def _on_claim(self, msg):
        try:
            claim = json.loads(msg.data)
            other = str(claim["run_id"])
        except (ValueError, KeyError, TypeError):
            return  # not one of ours: the owned-topic check still covers its publishers
        if other == self.run_id:
            return
        if run_order(other) < run_order(self.run_id):
            raise DomainConflict(
                f"ROS domain {_domain()} is in use by another crane-twin run (run id {other}, node "
                f"{claim.get('node')}, pid {claim.get('pid')} on {claim.get('host')}); this run "
                f"({self.run_id}) stops so that the first one stays clean. Give each twin a domain of its "
                "own: leave ROS_DOMAIN_ID unset (crane-twin run then leases a free one) or choose another")
        self._younger_seen = time.monotonic()

    def check(self):
        """Raise :class:`DomainConflict` if an owned topic has had a second publisher for too long."""
        now = time.monotonic()
        for topic in self.owned:
            infos = self.node.get_publishers_info_by_topic(topic)
            if len(infos) <= 1:
                self._crowded_since.pop(topic, None)
                continue
            since = self._crowded_since.setdefault(topic, now)
            # A younger run seen lately explains it: its nodes are stopping themselves.
            explained = self._younger_seen is not None and now - self._younger_seen < 10.0
            if now - since >= GRACE_S and not explained:
                names = ", ".join(sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos))
                raise DomainConflict(
                    f"{topic} has {len(infos)} publishers on ROS domain {_domain()} (nodes {names}); "
                    f"{self.node.get_fully_qualified_name()} publishes it and must be its only publisher: "
                    "another twin or program shares the domain. Give each twin a domain of its own "
                    "(leave ROS_DOMAIN_ID unset for crane-twin run to lease one) or stop the other publisher")
