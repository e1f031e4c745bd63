"""The contract of a scenario family, checked for every registered one (a new family is
tested by being registered): its config file, its parameters, its scene, the env checker; for a
stochastic family crash-imminence under keep/keep and determinism per seed, for a grid family
determinism per cell and keep/keep collisions in every cell the regulation says must be avoided
(`tests/sim/test_grids.py` checks the grids further); and `mixed` over the stochastic ones."""

import dataclasses
import math
import os
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import yaml
from gymnasium.utils.env_checker import check_env

import pipeline  # noqa: F401
from pipeline.sim import ENV_ID, KEEP, OBS_FEATURES, ROLES, ConfigError, CrashImminentEnv
from pipeline.sim.config import SPEEDS_MPS, ScenarioConfig
from pipeline.sim.families import FAMILIES, MIXED, FamilyParams, grid_families, stochastic_families
from pipeline.config import WarmupConfig, validate

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
NAMES = list(FAMILIES)
STOCHASTIC = list(stochastic_families())
GRIDS = list(grid_families())


def scene_config(name: str) -> dict:
    """An env config running `name`: a grid family needs a cell (its first)."""
    if name in GRIDS:
        return {"family": name, name: {"cell": FAMILIES[name].params().cells()[0].id}}
    return {"family": name}


def test_every_family_is_stochastic_or_a_grid_and_the_stochastic_ones_are_the_suite():
    assert set(STOCHASTIC) | set(GRIDS) == set(NAMES) and not set(STOCHASTIC) & set(GRIDS)
    assert STOCHASTIC == ["side_left", "side_right", "cut_in", "lead_brake", "drift", "double"]  # mixed's draw order
    assert GRIDS == ["r157_cut_in", "r157_cut_out", "r157_lead_brake", "ncap_ccrb"]


def run(env, action, seed):
    obs, info = env.reset(seed=seed)
    observations = [obs]
    while True:
        obs, _, terminated, truncated, info = env.step(action)
        observations.append(obs)
        if terminated or truncated:
            return np.array(observations), info


@pytest.mark.parametrize("name", NAMES)
def test_has_a_config_file_selecting_it(name, tiny):
    path = CONF_DIR / "scenario" / f"{name}.yaml"
    assert path.exists(), f"scenario={name} needs {path}"
    assert yaml.safe_load(path.read_text())["family"] == name
    app = validate(tiny("plan_eval", f"scenario={name}", "speed=25"))
    assert app.scenario.family == name and app.scenario.speed == 25
    assert isinstance(app.scenario.family_params(name), FAMILIES[name].params)


def test_every_scenario_config_file_is_a_family_or_mixed():
    files = {p.stem for p in (CONF_DIR / "scenario").glob("*.yaml")}
    assert files == {*FAMILIES, MIXED}


@pytest.mark.parametrize("name", NAMES)
def test_parameters_are_a_validated_dataclass_named_after_it(name):
    params = FAMILIES[name].params
    assert issubclass(params, FamilyParams) and params.FAMILY == name
    defaults = params()
    assert name in ScenarioConfig.keys() and getattr(ScenarioConfig(), name) == defaults
    for f in dataclasses.fields(params):
        if isinstance(getattr(defaults, f.name), bool):
            continue
        with pytest.raises(ConfigError, match=rf"scenario\.{name}\.{f.name}\b"):
            params(**{f.name: math.nan})


@pytest.mark.parametrize("name", STOCHASTIC)
def test_its_keys_are_set_under_its_name(name):
    field = dataclasses.fields(FAMILIES[name].params)[0]
    default = getattr(FAMILIES[name].params(), field.name)
    value = (max(default) if isinstance(default, list) else default) + 1.0
    env = CrashImminentEnv(config={"family": name, name: {field.name: value}})
    assert getattr(env.scenario.family_params(name), field.name) == value
    env.reset(seed=0, options={"config": {"speed": 15}})  # a later update keeps it
    assert getattr(env.scenario.family_params(name), field.name) == value
    with pytest.raises(ConfigError, match=rf"{name}\.no_such_key"):
        CrashImminentEnv(config={name: {"no_such_key": 1}})


def number_fields(name):
    defaults = FAMILIES[name].params()
    return [f.name for f in dataclasses.fields(defaults) if not isinstance(getattr(defaults, f.name), bool)]


@pytest.mark.parametrize("name", STOCHASTIC)
def test_every_number_parameter_is_a_value_or_a_valid_range(name):
    params = FAMILIES[name].params
    for key in number_fields(name):
        default = getattr(params(), key)
        low = min(default) if isinstance(default, list) else default
        params(**{key: [low, low + 1.0]})  # a range
        params(**{key: low})  # a fixed value
        with pytest.raises(ConfigError, match=rf"^scenario\.{name}\.{key}: must be a range \[low, high\] with low <= high"):
            params(**{key: [low + 1.0, low]})
        with pytest.raises(ConfigError, match=rf"^scenario\.{name}\.{key}: must be a number or a range"):
            params(**{key: [low, low, low]})
    for key in ("lane_change_start_s", "brake_mps2", "at_fault_ahead_m"):
        if key in number_fields(name):
            with pytest.raises(ConfigError, match=rf"^scenario\.{name}\.{key}: must be (>= 0|positive|at least)"):
                params(**{key: [-1.0, 1.0]})


def test_shared_follower_keys_take_ranges_too():
    assert ScenarioConfig.from_dict({"reaction_delay_s": [0.2, 0.4]}).reaction_delay_s == [0.2, 0.4]
    with pytest.raises(ConfigError, match=r"^scenario\.reaction_delay_s: must be a range \[low, high\] with low <= high"):
        ScenarioConfig.from_dict({"reaction_delay_s": [0.4, 0.2]})
    with pytest.raises(ConfigError, match=r"^scenario\.reaction_delay_s: must be >= 0"):
        ScenarioConfig.from_dict({"reaction_delay_s": [-0.1, 0.2]})
    with pytest.raises(ConfigError, match=r"^scenario\.follower_behind_m: must be at least one vehicle length"):
        ScenarioConfig.from_dict({"follower_behind_m": [4.0, 9.0]})


@pytest.mark.parametrize("name", STOCHASTIC)
def test_drawn_parameters_differ_across_seeds_stay_in_range_and_are_reported(name):
    env = CrashImminentEnv(config={"family": name})
    defaults = FAMILIES[name].params()
    drawn = [env.reset(seed=s)[1]["scenario_params"] for s in range(20)]
    for key in number_fields(name):
        default = getattr(defaults, key)
        values = [d[f"{name}.{key}"] for d in drawn]
        if isinstance(default, list):
            assert all(default[0] <= v <= default[1] for v in values), key
            assert len(set(values)) == len(values), key
        else:
            assert set(values) == {default}, key
    assert all(d["family"] == name and d["speed"] == env.scenario.speed for d in drawn)
    assert all(8.0 <= d["follower_behind_m"] <= 10.0 for d in drawn)


@pytest.mark.parametrize("name", STOCHASTIC)
def test_fixing_the_drawn_values_replays_the_episode(name):
    """What `info["scenario_params"]` says is what ran: set as fixed values, same episode."""
    env = CrashImminentEnv(config={"family": name})
    a, _ = run(env, KEEP, 11)
    params = env.reset(seed=11)[1]["scenario_params"]
    fixed = {k.split(".", 1)[1]: v for k, v in params.items() if k.startswith(f"{name}.") and k.split(".", 1)[1] in number_fields(name)}
    follower = {k: params[k] for k in ("follower_behind_m", "reaction_delay_s", "follower_time_headway_s")}
    b, _ = run(CrashImminentEnv(config={"family": name, name: fixed, **follower}), KEEP, 11)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", NAMES)
def test_scene_and_checker(name):
    env = gymnasium.make(ENV_ID, config=scene_config(name))
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (len(ROLES), len(OBS_FEATURES)) and np.isfinite(obs).all()
    assert info["family"] == name and sorted(info["roles"]) == sorted(ROLES) and info["roles"][0] == "cav"
    truth = env.unwrapped.state_matrix()  # rows by vehicle id: ROLES
    w = env.unwrapped.scenario.lane_width_m
    assert truth[0, 0:2] == pytest.approx([0.0, w])  # the CAV, middle lane
    assert truth[3, 1] == pytest.approx(w) and truth[3, 0] < truth[0, 0]  # the follower behind it


@pytest.mark.parametrize("name", STOCHASTIC)
def test_same_seed_same_episode_different_seed_differs(name):
    env = CrashImminentEnv(config={"family": name})
    actions = np.random.default_rng(5).integers(9, size=100)
    episodes = []
    for seed in (3, 3, 4):
        obs, info = env.reset(seed=seed)
        frames = [obs]
        for a in actions:
            obs, _, terminated, truncated, info = env.step(int(a))
            frames.append(obs)
            if terminated or truncated:
                break
        episodes.append((np.array(frames), info))
    (a, info_a), (b, info_b), (c, _) = episodes
    np.testing.assert_array_equal(a, b)
    assert info_a == info_b
    assert a.shape != c.shape or not np.array_equal(a, c)


@pytest.mark.parametrize("speed", SPEEDS_MPS)
@pytest.mark.parametrize("name", STOCHASTIC)
def test_keep_keep_crashes_on_a_fast_subset_of_seeds(name, speed):
    env = CrashImminentEnv(config={"family": name, "speed": speed})
    for seed in range(5):
        _, info = run(env, KEEP, seed)
        assert info["crashed"] and not info["success"], (name, speed, seed)


@pytest.mark.parametrize("name", GRIDS)
def test_a_grid_cell_is_the_same_episode_whatever_the_seed(name):
    env = CrashImminentEnv(config=scene_config(name))
    actions = np.random.default_rng(5).integers(9, size=400)
    episodes = []
    for seed in (3, 4):
        obs, info = env.reset(seed=seed)
        frames = [env.state_matrix()]
        for a in actions:
            obs, _, terminated, truncated, info = env.step(int(a))
            frames.append(env.state_matrix())
            if terminated or truncated:
                break
        episodes.append((np.array(frames), info["collision"]))
    np.testing.assert_array_equal(episodes[0][0], episodes[1][0])
    assert episodes[0][1] == episodes[1][1]


def must_avoid_cells(name: str, mu: float) -> list[str]:
    params, scenario = FAMILIES[name].params(), ScenarioConfig(friction_coefficient=mu)
    return [c.id for c in params.cells() if params.must_avoid(c.values, scenario)]


ROADS = [1.0, 0.6]  # dry, wet


@pytest.mark.parametrize("mu", ROADS)
@pytest.mark.parametrize("name", GRIDS)
def test_keep_keep_collides_in_must_avoid_cells_a_fast_subset(name, mu):
    """Where the regulation says a collision is never acceptable, driving on unchanged collides,
    on the dry and the wet road: the cells are real tests (every such cell: the slow test below).
    Grids whose catalogue has no such rule have none, and nothing is asserted of their cells."""
    cells = must_avoid_cells(name, mu)
    if name in ("r157_cut_in", "r157_lead_brake"):
        assert cells, f"{name}: the regulation's rule marks no cell"
    env = CrashImminentEnv(config={**scene_config(name), "friction_coefficient": mu})
    for cell in cells[:: max(1, len(cells) // 6)]:
        env.reset(seed=0, options={"config": {name: {"cell": cell}}})
        _, info = run_on(env, KEEP)
        assert info["crashed"], (name, cell)


@pytest.mark.slow
@pytest.mark.parametrize("mu", ROADS)
@pytest.mark.parametrize("name", GRIDS)
def test_keep_keep_collides_in_every_must_avoid_cell(name, mu):
    env = CrashImminentEnv(config={**scene_config(name), "friction_coefficient": mu})
    missed = []
    for cell in must_avoid_cells(name, mu):
        env.reset(seed=0, options={"config": {name: {"cell": cell}}})
        if not run_on(env, KEEP)[1]["crashed"]:
            missed.append(cell)
    assert not missed, missed


def run_on(env, action):
    """Step an env that was just reset with `action` until the episode ends."""
    while True:
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return obs, info


def test_mixed_draws_every_stochastic_family_and_never_a_grid():
    env = CrashImminentEnv(config={"family": MIXED})
    drawn = {env.reset(seed=s)[1]["family"] for s in range(10 * len(FAMILIES))}
    assert drawn == set(STOCHASTIC)


def test_warmup_defaults_cycle_through_every_stochastic_family():
    assert WarmupConfig().families == STOCHASTIC
    assert tuple(WarmupConfig().speeds) == SPEEDS_MPS
    with pytest.raises(ConfigError, match=r"^warmup\.families: must be among"):
        WarmupConfig(families=["r157_cut_in"])


def test_family_keys_on_the_command_line_are_typed_and_checked(tiny):
    app = validate(tiny("plan_eval", "scenario=mixed", "scenario.cut_in.brake_mps2=4"))
    assert app.scenario.cut_in.brake_mps2 == 4.0 and app.scenario.side_left == FAMILIES["side_left"].params()
    with pytest.raises(ConfigError, match=r"^scenario\.cut_in\.brake_mps2: must be >= 0, got 'hard'"):
        validate(tiny("plan_eval", "scenario.cut_in.brake_mps2=hard"))
    app = validate(tiny("plan_eval", "scenario.cut_in.brake_mps2=[3,5]"))
    assert app.scenario.cut_in.brake_mps2 == [3.0, 5.0]
    with pytest.raises(ConfigError, match=r"^scenario\.cut_in\.brake_mps2: must be a range"):
        validate(tiny("plan_eval", "scenario.cut_in.brake_mps2=[5,3]"))
    with pytest.raises(ConfigError, match=r"^scenario\.cut_in\.brake_mps2: must be >= 0, got -1"):
        validate(tiny("plan_eval", "scenario.cut_in.brake_mps2=-1"))


WEAVE = '''
from dataclasses import dataclass
from typing import ClassVar

from pipeline.sim.families import register_family
from pipeline.sim.families.lane_change import LaneChangeParams, place_lane_change


@dataclass
class WeaveParams(LaneChangeParams):
    FAMILY: ClassVar[str] = "weave"
    lane_change_duration_s: float = 4.0


register_family(WeaveParams, lambda params, scene: place_lane_change(params, scene, lane=0, ahead_m=0.0))
'''

CHECK = '''
import sys
import weave  # registered before the config schema is built, as the registry's import would be
from hydra import compose, initialize_config_dir
from pipeline.config import WarmupConfig, validate
from pipeline.sim.env import CrashImminentEnv

conf, extra = sys.argv[1:]
with initialize_config_dir(config_dir=conf, version_base="1.3"):
    cfg = compose("plan_eval", [f"hydra.searchpath=[file://{extra}]", "scenario=weave",
                                "scenario.weave.lane_change_duration_s=3", "paths.run_dir=/tmp/unused"])
app = validate(cfg)
assert app.scenario.family == "weave" and app.scenario.weave.lane_change_duration_s == 3.0
assert WarmupConfig().families[-1] == "weave"
_, info = CrashImminentEnv(config={"family": "weave"}).reset(seed=0)
assert info["family"] == "weave"
env = CrashImminentEnv(config={"family": "mixed"})
assert "weave" in {env.reset(seed=s)[1]["family"] for s in range(40)}
print("ok")
'''


def test_a_new_family_is_a_module_and_a_yaml_file(tmp_path):
    """README "Extending": a module that registers a family plus conf/scenario/<name>.yaml (here
    in an extra config folder on Hydra's search path) give `scenario=<name>`, its typed keys,
    `mixed` draws and warm-up defaults. In a fresh process: families register at import."""
    (tmp_path / "weave.py").write_text(WEAVE)
    (tmp_path / "extra" / "scenario").mkdir(parents=True)
    (tmp_path / "extra" / "scenario" / "weave.yaml").write_text("family: weave\nspeed: ${speed}\n")
    repo = CONF_DIR.parent
    proc = subprocess.run(
        [sys.executable, "-c", CHECK, str(CONF_DIR), str(tmp_path / "extra")],
        cwd=repo, env={**os.environ, "PYTHONPATH": f"{tmp_path}:{repo}"},
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stderr[-3000:]


@pytest.mark.parametrize("family", STOCHASTIC)
def test_nominal_params_fix_every_range_at_its_midpoint(family):
    params = FAMILIES[family].params()
    nominal = params.nominal()
    for name, value in nominal.items():
        default = getattr(params, name)
        if isinstance(default, list):
            assert value == pytest.approx((default[0] + default[1]) / 2), name
        else:
            assert value == default, name
    rng = np.random.default_rng(0)
    assert FAMILIES[family].params(**nominal).drawn(rng).nominal() == nominal  # nothing left to draw
