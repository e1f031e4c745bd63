"""Every config composes and validates; bad values fail naming the key, before any work."""

import pytest

from pipeline.config import validate
from pipeline.errors import ConfigError
from tests.conftest import CONF_DIR

STAGE_CONFIGS = sorted(p.stem for p in CONF_DIR.glob("*.yaml") if p.stem != "config")
GROUP_OPTIONS = [
    (group.name, option.stem)
    for group in sorted(CONF_DIR.iterdir())
    if group.is_dir() and group.name not in ("hydra", "experiment")
    for option in sorted(group.glob("*.yaml"))
]


@pytest.mark.parametrize("name", STAGE_CONFIGS)
def test_stage_config_composes_and_validates(tiny, name):
    app = validate(tiny(name))
    assert app.stage == name


@pytest.mark.parametrize("group, option", GROUP_OPTIONS)
def test_every_group_option_validates(tiny, group, option):
    validate(tiny("train_predictors", f"{group}={option}"))


def test_scenario_speed_follows_the_top_level_key(tiny):
    assert validate(tiny("train_predictors", "speed=25")).scenario.speed == 25


@pytest.mark.parametrize(
    "override, key",
    [
        ("speed=-5", "speed"),
        ("n=0", "n"),
        ("h=0", "h"),
        ("episodes=0", "episodes"),
        ("predictor.lr=-1", "predictor.lr"),
        ("predictor.kind=trans/former", "predictor.kind"),
        ("scenario.family=head_on", "family"),
        ("scenario.duration=0", "duration"),
        ("warmup.families=[u_turn]", "warmup.families"),
        ("retrain.eval_episodes=-1", "retrain.eval_episodes"),
    ],
)
def test_bad_values_name_the_key(tiny, override, key):
    with pytest.raises(ConfigError, match=key):
        validate(tiny("retrain" if override.startswith("retrain.") else "train_predictors", override))


def test_misspelt_key_fails_at_composition_naming_it(tiny):
    with pytest.raises(Exception, match="spead"):
        tiny("train_predictors", "scenario.spead=3")
    with pytest.raises(Exception, match="epoch"):
        tiny("train_predictors", "predictor.epoch=3")


def test_wrong_type_names_the_key(tiny):
    with pytest.raises(Exception, match=r"\bn\b.*many|many.*\bn\b"):
        validate(tiny("train_predictors", "n=many"))


@pytest.mark.parametrize(
    "override, message",
    [
        ("+spead=20", r"^spead: unknown key .*did you mean `speed`"),
        ("+scenario.bogus=1", r"^scenario\.bogus: unknown key \(not in the ScenarioConfig schema\)"),
        ("+predictor.epoch=3", r"^predictor\.epoch: unknown key .*did you mean `predictor\.epochs`"),
        ("+predictor.net.hiden=3", r"^predictor\.net\.hiden: unknown key \(not an argument of pipeline\.predictors\.models\.LinReg\)"),
        ("+planner.optimizer.iteration=3", r"^planner\.optimizer\.iteration: unknown key .*RandomShooting"),
        ("+planner.cost.lamda=1", r"^planner\.cost\.lamda: unknown key .*did you mean `planner\.cost\.lam`"),
        ("+planner.rng=1", r"^planner\.rng: unknown key \(supplied at run time"),
    ],
)
def test_keys_added_with_plus_are_refused_too(tiny, override, message):
    with pytest.raises(ConfigError, match=message):
        validate(tiny("plan_eval", override))


@pytest.mark.parametrize(
    "override, key",
    [
        ("planner.cost.lam=inf", r"planner\.cost\.lam"),
        ("warmup.speeds=[15,inf]", r"warmup\.speeds\[1\]"),
        ("predictor.weight_decay=nan", r"predictor\.weight_decay"),
        ("planner.discount=nan", r"planner\.discount"),
    ],
)
def test_every_number_must_be_finite(tiny, override, key):
    """Refused naming the key: by the finiteness check, or first by a range check that NaN fails."""
    with pytest.raises(ConfigError, match=rf"^{key}: .*(finite number, got inf|got nan)"):
        validate(tiny("plan_eval", override))


def test_paper_sweep_experiment_sets_the_grid_and_20_episodes(tmp_path):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("plan_eval", ["+experiment=paper_sweep", f"paths.run_dir={tmp_path}"], return_hydra_config=True)
    assert cfg.episodes == 20
    params = cfg.hydra.sweeper.params
    assert (params.speed, params.n, params.h) == ("15,20,25", "5,10,20,30", "1,3,5,7,10")
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher")


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["planner.cost.circles=0"], r"^planner\.cost\.circles: must be an integer >= 1"),
        (["planner.cost.t_safe_s=-1"], r"^planner\.cost\.t_safe_s: must be positive"),
        (["planner.discount=1.5"], r"^planner\.discount: must lie in \(0, 1\]"),
        (["planner.tail_steps=-2"], r"^planner\.tail_steps: must be >= 0"),
        (["planner.crash_check=maybe"], r"^planner\.crash_check: must be"),
        (["planner.intent_probability=1.5"], r"^planner\.intent_probability: must lie in \[0, 1\)"),
        (["planner.intent_duration_s=0"], r"^planner\.intent_duration_s: must be positive"),
        (["planner.intent_probability=0.1", "planner.risk=cvar"], r"^planner\.intent_probability: not defined with risk=cvar"),
        (["planner.intent_probability=0.1", "planner.particles=5"], r"^planner\.intent_probability: intent hypotheses extend one"),
        (["planner.intent_when=sometimes"], r"^planner\.intent_when: must be one of \('always', 'boxed'\), got 'sometimes'"),
        (["planner.envelope_cost=-1"], r"^planner\.envelope_cost: must be >= 0"),
        (["planner.envelope_margin=0"], r"^planner\.envelope_margin: must be positive"),
        (["planner=cem", "planner.optimizer.iterations=0"], r"^planner\.optimizer\.iterations: must be positive"),
        (["planner.optimizer.n=ten"], r"^planner\.optimizer\.n: must be a int"),
        (["planner=brake", "planner.ttc_threshold_s=0"], r"^planner\.ttc_threshold_s: must be positive"),
        (["planner=idm", "planner.accel_deadband_mps2=-1"], r"^planner\.accel_deadband_mps2: must be >= 0"),
        (["planner=icem", "planner.optimizer.elites=0"], r"^planner\.optimizer\.elites: must lie in \(0, 1\]"),
        (["planner=icem", "planner.optimizer.distinct=3"], r"^planner\.optimizer\.distinct: must be a bool, got 3"),
        (["predictor=fcn", "predictor.net.hidden=0"], r"^predictor\.net\.hidden: must be positive"),
        (["~planner.cost"], r"^planner\.cost: missing \(a required argument of pipeline\.planning\.agents\.MPCAgent\)"),
        (["planner.optimizer._target_=pipeline.planning.nothing.Here"], r"^planner\.optimizer\._target_: cannot import"),
    ],
)
def test_component_values_are_checked_against_their_targets(tiny, overrides, message):
    with pytest.raises(ConfigError, match=message):
        validate(tiny("plan_eval", *overrides))


@pytest.mark.parametrize(
    "override, new",
    [
        ("+planner.cem_iterations=3", "planner.optimizer.iterations"),
        ("+planner.constant_candidates=true", "planner.optimizer.constant_candidates"),
        ("+planner.cost.T_safe=4", "planner.cost.t_safe_s"),
        ("+planner.cost.lambda=1", "planner.cost.lam"),
        ("+planner.cost.discount=0.9", "planner.discount"),
        ("+planner.kind=mpc", r"the planner.s `_target_` \(pick one with `planner=<name>`"),
    ],
)
def test_old_planner_spellings_are_refused_with_their_new_name(tiny, override, new):
    with pytest.raises(ConfigError, match=rf"renamed, it is `?{new}"):
        validate(tiny("plan_eval", override))


@pytest.mark.parametrize("group", ["planner/optimizer", "planner/cost"])
def test_every_planner_component_option_validates(tiny, group):
    for option in sorted((CONF_DIR / group).glob("*.yaml")):
        validate(tiny("plan_eval", f"{group}={option.stem}"))


@pytest.mark.parametrize("experiment", sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml")))
def test_every_experiment_composes_and_validates(tmp_path, experiment):
    pytest.importorskip("hydra_plugins.hydra_optuna_sweeper")  # tune_cost selects the optuna sweeper
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("plan_eval", [f"+experiment={experiment}", f"paths.run_dir={tmp_path}"])
    validate(cfg)


def test_long_horizon_sets_the_planner_it_documents(tmp_path):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        app = validate(compose("plan_eval", ["+experiment=long_horizon", f"paths.run_dir={tmp_path}"]))
    planner = app.planner
    assert (app.h, planner["optimizer"]["horizon"], planner["tail_steps"], planner["optimizer"]["constant_candidates"]) == (10, 10, 10, True)


def test_the_hard_preset_sets_its_scenario_and_its_own_folders_and_combines_with_a_planner_experiment(tmp_path):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        plain = validate(compose("plan_eval", [f"paths.run_dir={tmp_path}"]))
        hard = validate(compose("plan_eval", ["+experiment=hard", f"paths.run_dir={tmp_path}"]))
        both = validate(compose("plan_eval", ["+experiment=[hard,long_horizon]", f"paths.run_dir={tmp_path}"]))
    sc = hard.scenario
    assert (sc.family, sc.traffic_vehicles, sc.sensor_noise_pos_m, sc.sensor_noise_vel_mps) == ("mixed", 8, 0.2, 0.2)
    assert hard.paths.warmup_buffer != plain.paths.warmup_buffer and "hard" in hard.paths.warmup_buffer
    assert hard.paths.models_dir != plain.paths.models_dir and hard.predictor.artifact.startswith(hard.paths.models_dir)
    assert both.scenario.traffic_vehicles == 8 and both.h == 10 and both.planner["tail_steps"] == 10


def test_the_planners_benchmark_merges_experiments_into_one_selection():
    from benchmarks.planners import with_experiments

    assert with_experiments(["+experiment=hard", "+experiment=long_horizon", "n=30"]) == ["n=30", "+experiment=[hard,long_horizon]"]
    assert with_experiments(["scenario=mixed", "n=30"]) == ["scenario=mixed", "n=30"]
