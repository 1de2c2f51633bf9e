"""The package's share files (``config/``, ``urdf/``, ``foxglove/``), found one way everywhere.

A source tree or editable install has them beside the package; a pip or
colcon install under ``<prefix>/share/crane_twin`` (setup.py's
``data_files``); a sourced ROS workspace through the ament index.
"""
from __future__ import annotations

import sys
from pathlib import Path

from crane_twin.errors import ConfigError

__all__ = ["share_file"]

PACKAGE = "crane_twin"


def _candidates(relative: str) -> list[Path]:
    found = [Path(__file__).resolve().parents[1] / relative,  # source tree / editable install
             Path(sys.prefix) / "share" / PACKAGE / relative]  # pip install
    try:  # a colcon/ament install; ament_index is optional
        from ament_index_python.packages import get_package_share_directory
        found.append(Path(get_package_share_directory(PACKAGE)) / relative)
    except Exception:  # not installed, or the package is not indexed
        pass
    return found


def share_file(relative: str) -> Path:
    """Path of the package's share file ``relative`` (e.g. ``"config/crane.yaml"``).

    Raises
    ------
    ConfigError
        It is in none of the places searched (named in the message).
    """
    candidates = _candidates(relative)
    for path in candidates:
        if path.is_file():
            return path
    raise ConfigError(f"{relative} not found; looked in " + ", ".join(str(p) for p in candidates))
