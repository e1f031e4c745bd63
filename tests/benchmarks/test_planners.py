"""benchmarks/planners.py: every named configuration composes with the hard preset."""

import pytest
from hydra import compose, initialize_config_dir

import pipeline.config  # noqa: F401  (registers the config schema Hydra composes against)
from benchmarks.planners import CONFIGS, preset_overrides, with_experiments
from tests.conftest import CONF_DIR


@pytest.mark.parametrize("name", list(CONFIGS))
def test_every_configuration_composes_on_the_hard_preset(name):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("plan_eval", with_experiments([*preset_overrides("hard"), *CONFIGS[name], "predictor=linreg"]))
    assert cfg.scenario.traffic_vehicles == 8 and cfg.planner.name
