"""Shared setup of the tests. The folders mirror the package's layers (core, sim, tools, io,
cli, nodes) plus project (packaging, docs, architecture); helpers live beside this file
(rosutil, cliutil, paramcases, scripted, standin_driver), never in a test module.

Markers by folder: every test under nodes/ starts ROS node processes and is marked ``ros``
(``make test-fast`` leaves them out); elsewhere a test that starts nodes says so itself."""

import os
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))
os.environ.setdefault("MPLBACKEND", "Agg")

#: folder -> the markers every test in it carries
FOLDER_MARKERS = {"nodes": ("ros",)}


def pytest_collection_modifyitems(config, items):
    for item in items:
        try:
            folder = Path(str(item.fspath)).resolve().relative_to(HERE).parts[0]
        except ValueError:
            continue
        for name in FOLDER_MARKERS.get(folder, ()):
            item.add_marker(getattr(pytest.mark, name))
