"""Where the installed parameter files are."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from flexlink_control.core.errors import ConfigError

__all__ = ["config_dir", "config_path"]


def config_dir() -> Path:
    """The config/ directory: repository checkout, pip prefix, or the ament share directory."""
    candidates = [Path(__file__).resolve().parents[2] / "config"]  # the checkout: core/, package
    candidates.append(Path(sys.prefix) / "share" / "flexlink_control" / "config")
    try:  # a colcon / ROS install
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory("flexlink_control")) / "config")
    except Exception:  # noqa: BLE001 - not an ament install, or no ament_index_python
        pass
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / "share" / "flexlink_control" / "config")
    for c in candidates:
        if (c / "fo_smc.yaml").is_file():
            return c
    raise ConfigError(
        "cannot find the installed config/ directory of flexlink_control (looked in "
        + ", ".join(map(str, candidates))
        + ")"
    )


def config_path(name: str) -> Path:
    """A shipped config file by name (from the install's share folder or the checkout).

    Parameters
    ----------
    name : str
        The file's path under config/ (for example "practice_arm/fo_smc.yaml").
    """
    return config_dir() / name
