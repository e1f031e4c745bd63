"""The baselines own what they measure: no planner cost reaches them."""

import numpy as np
import pytest

from pipeline.config import validate
from pipeline.errors import ConfigError
from pipeline.planning.baselines import BrakeAgent
from tests.conftest import CONF_DIR
from tests.planning.helpers import env_after

BASELINES = ["aeb", "brake", "cc_driver", "idm", "noop"]


@pytest.mark.parametrize("name", BASELINES)
def test_a_baseline_takes_no_cost_and_refuses_one(tiny, name):
    app = validate(tiny("plan_eval", f"planner={name}"))
    assert "cost" not in app.planner
    with pytest.raises(ConfigError, match=r"^planner\.cost: unknown key"):
        validate(tiny("plan_eval", f"planner={name}", "+planner/cost=paper"))


def test_the_planners_without_a_cost_are_exactly_the_baselines(tiny):
    names = sorted(p.stem for p in (CONF_DIR / "planner").glob("*.yaml"))
    learned = ["sb3"]  # a model-free peer's saved policy: no cost either, but trained, not hand-written
    assert sorted(n for n in names if "cost" not in validate(tiny("plan_eval", f"planner={n}")).planner) == sorted(BASELINES + learned)


def test_brake_brakes_below_its_own_threshold_to_a_car_ahead():
    env, _ = env_after(0, family="lead_brake")
    obs = env.state_matrix()
    agent = BrakeAgent(ttc_threshold_s=1.5, d_s_m=0.5, circles=3)
    agent.reset(env, obs)
    assert agent.act(env, obs) == 3 * 1 + 1  # nothing closing in yet: hold, straight
    close = obs.copy()
    ahead = int(np.argmax(close[1:, 0] - close[0, 0] > 0)) + 1
    close[ahead, 0:2] = close[0, 0:2] + [8.0, 0.0]
    close[ahead, 2:4] = close[0, 2:4] - [10.0, 0.0]  # 8 m ahead, closing at 10 m/s: TTC < 1.5 s
    assert agent.act(env, close) == 0 * 3 + 1  # brake, straight
