"""Run ids: which of two runs that meet on one ROS domain is the older (no rclpy).

``crane-twin run`` makes the id before any node starts and hands it to every
node; :mod:`crane_twin.nodes.guard` compares the ids its claims carry. Apart
from the guard so that the command itself does not import rclpy for it
(~0.12 CPU-s of its start).
"""
from __future__ import annotations

import os
import time

__all__ = ["new_run_id", "run_order"]


def new_run_id() -> str:
    """A run id for this process, ``run-<start time ns>-<pid>`` (later runs sort after earlier ones)."""
    return f"run-{time.time_ns()}-{os.getpid()}"


def run_order(run_id: str):
    """Sort key of a run id (:func:`new_run_id`): the older run first (malformed ids last, by text)."""
    parts = run_id.split("-")
    try:
        return (0, int(parts[1]), int(parts[2]), run_id)
    except (IndexError, ValueError):
        return (1, 0, 0, run_id)
