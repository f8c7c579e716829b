"""Shared fixtures for the Python tests of multi_arm_planner (ROS-free: only the public API)."""

import copy

import pytest
import yaml

from multi_arm_planner import Cell, cell_config


@pytest.fixture(scope="module")
def cell():
    """The default cell, loaded once per module (~0.2 s). Tests that edit it must use `fresh_cell`."""
    return Cell.load()


@pytest.fixture
def fresh_cell():
    """A default cell of its own, for tests that add objects or change the padding."""
    return Cell.load()


@pytest.fixture
def default_config():
    """The default configuration file as a plain dict, for tests that derive variants of it."""
    with open(cell_config.DEFAULT_CONFIG) as f:
        return copy.deepcopy(yaml.safe_load(f))


@pytest.fixture
def write_config(tmp_path):
    """write_config(cfg_or_text, name) -> path of a configuration file in tmp_path."""
    def write(cfg, name="cell.yaml"):
        path = tmp_path / name
        path.write_text(cfg if isinstance(cfg, str) else yaml.safe_dump(cfg, sort_keys=False))
        return str(path)
    return write
