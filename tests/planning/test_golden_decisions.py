"""Same seeds, same decisions: every planner's actions on a few seeded episodes, recorded as digests
so that a refactor of the planning code can be checked to change no decision.

The predictors are a hand-made, physically plausible linear pair (no training, so nothing
depends on torch's training numerics): positions advance by the velocities, the CAV's
velocity follows its pedal and wheel commands, HDVs keep their velocity. A digest changes
only if a planner chooses a different action somewhere, or the scenario changes. When a
change is *meant* to alter behaviour (new physics, a new scenario geometry), re-record the
digests with `python -m tests.planning.test_golden_decisions` and say so in the commit.
"""

from __future__ import annotations

import hashlib
import sys

import numpy as np
import pytest
import torch

from pipeline.config import validate
from pipeline.evaluation import evaluate
from pipeline.predictors.artifact import save_pair
from pipeline.predictors.predictor import Predictor
from tests.conftest import make_predictor
from pipeline.sim.env import DT_S

WINDOW = 5
BASE = ["speed=20", "scenario=mixed", "episodes=2", "seed=0", "predictor=linreg"]  # the pair below is linear
CASES = {  # name -> overrides of plan_eval (2 episodes each, speed 20, mixed, seed 0)
    "mpc": ["planner=mpc", "h=3"],
    "mpc_paper": ["planner=mpc_paper", "h=3"],
    "paper": ["+experiment=paper"],
    "cem": ["planner=cem", "h=3"],
    "long_horizon": ["+experiment=long_horizon"],
    "oracle": ["planner=oracle", "n=5", "h=2", "episodes=1"],
    "oracle_cem": ["planner=oracle_cem", "n=4", "h=2", "episodes=1"],
    "noop": ["planner=noop"],
    "brake": ["planner=brake"],
    "idm": ["planner=idm"],
    "aeb": ["planner=aeb"],
    "cc_driver": ["planner=cc_driver"],
    "icem": ["planner=icem", "h=3"],
    "mppi": ["planner=mppi", "h=3"],
    "crash_check": ["planner=mpc", "h=3", "planner.cost.terms.crash.predicted=true"],
    "long_horizon_cem": ["+experiment=long_horizon_cem"],
    "escape": [],  # the defaults
    "short_plan": ["+experiment=short_plan"],
    "icem_short_plan": ["+experiment=icem_short_plan"],
    "known_ego": ["planner/dynamics=known_ego", "episodes=1"],
    "known_hdv": ["planner/dynamics=known_hdv", "episodes=1"],
    "known": ["planner/dynamics=known", "episodes=1"],
}
GOLDEN = {  # recorded for the stochastic six-family suite; every planner config and experiment preset
    "aeb": "0/2 611e32bdf2129b65",
    "brake": "1/2 8c819b54b801ec85",
    "cc_driver": "0/2 3d9b450e648a635a",
    "cem": "1/2 db555d9605bf1d5b",
    "crash_check": "0/2 160e4b47b5465c14",
    "escape": "1/2 d5874c79c4c25ec4",
    "icem": "0/2 e4d8290a1584f824",
    "icem_short_plan": "1/2 d9951dbc13abcae5",
    "idm": "1/2 28346bbb16378d4b",
    "known": "1/1 77d4e961125379cb",
    "known_ego": "1/1 f6cca377c66070e1",
    "known_hdv": "1/1 7ced36c09913ca56",
    "long_horizon": "1/2 85771dee41ecd365",
    "long_horizon_cem": "1/2 7300252ad3443ec6",
    "mpc": "0/2 160e4b47b5465c14",
    "mpc_paper": "0/2 bfaf020944fe9191",
    "mppi": "0/2 7f0fadbf5c87febf",
    "noop": "0/2 3d9b450e648a635a",
    "oracle": "0/1 6d2515f066ec0848",
    "oracle_cem": "0/1 7a32146c50a2b63b",
    "paper": "0/2 bfaf020944fe9191",
    "short_plan": "1/2 9326db1f38f41e96",
}


def handmade_pair(window: int = WINDOW) -> dict[str, Predictor]:
    """linreg predictors with fixed weights (identity normalisation): x += dt vx, y += dt vy;
    the CAV's vx += dt (3 throttle - 8 brake), vy += dt 20 wheel; HDVs at constant velocity."""
    preds = {}
    for agent in ("cav", "hdv"):
        p = make_predictor("linreg", agent, window)
        f = p.in_features
        w = torch.zeros(6, window * f, dtype=torch.float32)
        last = (window - 1) * f
        w[0, last + 2] = DT_S  # dx from vx
        w[1, last + 3] = DT_S  # dy from vy
        if agent == "cav":
            w[2, last + 6] = 3.0 * DT_S  # dvx from throttle
            w[2, last + 8] = -8.0 * DT_S  # dvx from brake
            w[3, last + 7] = 20.0 * DT_S  # dvy from the wheel
        with torch.no_grad():
            p.net.linear.weight.copy_(w)
            p.net.linear.bias.zero_()
        preds[agent] = p
    return preds


def decisions_digest(app, models_dir) -> str:
    metrics, frame, _ = evaluate(app, models_dir=models_dir, progress=False)
    cav = frame[frame["vehicle_id"] == 0].sort_values(["episode", "step"])
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(cav["action"].to_numpy(dtype=np.int64)).tobytes())
    h.update(",".join(cav.groupby("episode")["collision"].last()).encode())
    return f"{metrics['successes']}/{metrics['episodes']} {h.hexdigest()[:16]}"


def _app(tiny, overrides):
    return validate(tiny("plan_eval", *BASE, *overrides))


@pytest.mark.parametrize("name", sorted(CASES))
def test_same_seeds_give_the_same_decisions(tiny, tmp_path, name):
    folder = save_pair(handmade_pair(), tmp_path / "pair")
    assert decisions_digest(_app(tiny, CASES[name]), folder) == GOLDEN[name]


if __name__ == "__main__":  # re-record: python -m tests.planning.test_golden_decisions
    import tempfile
    from pathlib import Path

    from tests.conftest import compose

    with tempfile.TemporaryDirectory() as d:
        folder = save_pair(handmade_pair(), Path(d) / "pair")
        base = [f"paths.data_dir={d}/data", f"paths.output_dir={d}/outputs", f"paths.run_dir={d}/run", "tracking.enabled=false"]
        for name in sorted(CASES):
            app = validate(compose("plan_eval", base + [*BASE, *CASES[name]]))
            print(f'    "{name}": "{decisions_digest(app, folder)}",', file=sys.stdout, flush=True)
