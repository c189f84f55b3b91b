"""flexlink_control.core.parameters.config: flat validated parameters to frozen configurations."""

from __future__ import annotations

import dataclasses

import pytest

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.parameters.config import ControllerConfig, JointsConfig, PlantConfig
from flexlink_control.sim.loader import controller_params, plant_params


def test_controller_config_carries_the_files_values_frozen():
    p = controller_params()
    cfg = ControllerConfig.from_params(p)
    assert cfg.control.u_max == p["control.u_max"] and cfg.dt == pytest.approx(1 / p["rate_hz"])
    assert cfg.verify.truth_modes == p["verify.truth_modes"]
    assert cfg.verify.sensor_noise == (0.0, 0.0) and not cfg.verify.noisy_sensors
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.control.u_max = 1.0  # type: ignore[misc]
    noisy = ControllerConfig.from_params({**p, "verify.sensor_noise": [1e-5, 0.0]})
    assert noisy.verify.noisy_sensors


def test_a_typo_is_refused_naming_the_closest_parameter():
    p = controller_params()
    with pytest.raises(ConfigError, match=r"unknown parameter 'control.u_mx'.*control.u_max"):
        ControllerConfig.from_params({**p, "control.u_mx": 0.4})


def test_a_value_out_of_range_is_refused_on_coercion():
    with pytest.raises(ConfigError, match="verify.sensor_noise"):
        ControllerConfig.from_params({**controller_params(), "verify.sensor_noise": [-1.0, 0.0]})


def test_joints_command_index():
    j = JointsConfig(hub="hub", tip="tip", command=("other", "hub"))
    assert j.command_index == 1
    with pytest.raises(ConfigError, match="must contain the hub joint"):
        _ = JointsConfig(hub="hub", tip="tip", command=("other",)).command_index


def test_plant_config_from_the_shipped_file():
    p = plant_params()
    c = PlantConfig.from_params(p)
    assert c.noise_std == tuple(p["noise_std"]) and c.dt == pytest.approx(1 / p["rate_hz"])
    with pytest.raises(ConfigError, match="unknown parameter"):
        PlantConfig.from_params({**p, "noise_sdt": [0.0, 0.0]})
