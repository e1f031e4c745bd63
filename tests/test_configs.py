"""Every config composes and validates; bad values fail naming the key, before any work."""

import pytest

from pipeline.config import validate
from pipeline.errors import ConfigError, did_you_mean
from tests.conftest import CONF_DIR

STAGE_CONFIGS = sorted(p.stem for p in CONF_DIR.glob("*.yaml") if p.stem != "config")
GROUP_OPTIONS = [
    (group.name, option.stem)
    for group in sorted(CONF_DIR.iterdir())
    if group.is_dir() and group.name not in ("hydra", "experiment", "configuration")  # added with +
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
        ("n=1000000000", "n: must be at most 10000"),  # refused before any array is made
        ("h=100000", "h: must be at most 200 steps"),
        ("episodes=0", "episodes"),
        ("scenario.duration=1000", "scenario.duration: must be at most 120 s"),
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
        ("+planner.optimizer.iteration=3", r"^planner\.optimizer\.iteration: unknown key .*CEM.*did you mean `planner\.optimizer\.iterations`"),
        ("+planner.cost.discont=1", r"^planner\.cost\.discont: unknown key .*did you mean `planner\.cost\.discount`"),
        ("+planner.cost.terms.ttc.circle=1", r"^planner\.cost\.terms\.ttc\.circle: unknown key .*did you mean `planner\.cost\.terms\.ttc\.circles`"),
        ("+planner.rng=1", r"^planner\.rng: unknown key \(supplied at run time"),
        ("+tracking.episodes=3", r"^tracking\.episodes: unknown key \(not in the TrackingConfig schema\); did you mean `episodes`\?$"),
    ],
)
def test_keys_added_with_plus_are_refused_too(tiny, override, message):
    with pytest.raises(ConfigError, match=message):
        validate(tiny("plan_eval", override))


@pytest.mark.parametrize(
    "override, key",
    [
        ("planner.cost.terms.road_edges.weight=inf", r"planner\.cost\.terms\.road_edges\.weight"),
        ("warmup.speeds=[15,inf]", r"warmup\.speeds\[1\]"),
        ("predictor.weight_decay=nan", r"predictor\.weight_decay"),
        ("planner.cost.discount=nan", r"planner\.cost\.discount"),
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
        (["planner.cost.terms.ttc.circles=0"], r"^planner\.cost\.terms\.ttc\.circles: must be >= 1, got 0"),
        (["planner.cost.terms.ttc.circles=2.5"], r"^planner\.cost\.terms\.ttc\.circles: must be an int, got 2\.5"),
        (["planner.cost.terms.ttc.t_safe_s=-1"], r"^planner\.cost\.terms\.ttc\.t_safe_s: must be positive"),
        (["planner.cost.discount=1.5"], r"^planner\.cost\.discount: must lie in \(0, 1\]"),
        (["planner.cost.tail_steps=-2"], r"^planner\.cost\.tail_steps: must be >= 0"),
        (["planner.cost.risk=worst"], r"^planner\.cost\.risk: must be one of \('mean', 'max', 'cvar'\), got 'worst'"),
        (["planner.cost.terms.crash.predicted=maybe"], r"^planner\.cost\.terms\.crash\.predicted: must be"),
        (["planner.cost.terms.crash.weight=-1"], r"^planner\.cost\.terms\.crash\.weight: must be >= 0"),
        (["+planner/cost/terms=envelope", "planner.cost.terms.envelope.margin=0"], r"^planner\.cost\.terms\.envelope\.margin: must be positive"),
        (["planner.dynamics.particles=0"], r"^planner\.dynamics\.particles: must be positive"),
        (["planner.dynamics.propagation=ts2"], r"^planner\.dynamics\.propagation: must be one of \('expectation', 'ts1', 'tsinf'\)"),
        (["planner=cem", "planner.optimizer.iterations=0"], r"^planner\.optimizer\.iterations: must be positive"),
        (["planner.optimizer.n=ten"], r"^planner\.optimizer\.n: must be an int"),
        (["planner=brake", "planner.ttc_threshold_s=0"], r"^planner\.ttc_threshold_s: must be positive"),
        (["planner=idm", "planner.accel_deadband_mps2=-1"], r"^planner\.accel_deadband_mps2: must be >= 0"),
        (["planner=icem", "planner.optimizer.elites=0"], r"^planner\.optimizer\.elites: must lie in \(0, 1\]"),
        (["planner=icem", "planner.optimizer.distinct=3"], r"^planner\.optimizer\.distinct: must be a bool, got 3"),
        (["planner/dynamics=known_hdv", "planner.dynamics.known_roles=[at_fualt]"], r"^planner\.dynamics\.known_roles: must be null \(every HDV\) or a list of distinct HDV roles"),
        (["planner/dynamics=known", "planner.dynamics.known_roles=[lead,lead]"], r"^planner\.dynamics\.known_roles: must be null"),
        (["predictor=fcn", "predictor.net.hidden=0"], r"^predictor\.net\.hidden: must be positive"),
        (["predictor=fcn", "predictor.loss_steps=0"], r"^predictor\.loss_steps: must be positive"),
        (["predictor=ensemble", "predictor.loss_steps=51"], r"^predictor\.loss_steps: must be at most 50"),
        (["~planner.cost"], r"^planner\.cost: missing \(a required argument of pipeline\.planning\.agents\.MPCAgent\)"),
        (["~planner.cost.terms.ttc.weight"], r"^planner\.cost\.terms\.ttc\.weight: missing \(a required argument of pipeline\.planning\.terms\.VehicleTTC\)"),
        (["planner.optimizer._target_=pipeline.planning.nothing.Here"], r"^planner\.optimizer\._target_: cannot import"),
    ],
)
def test_component_values_are_checked_against_their_targets(tiny, overrides, message):
    with pytest.raises(ConfigError, match=message):
        validate(tiny("plan_eval", *overrides))


@pytest.mark.parametrize("group", ["planner/optimizer", "planner/cost", "planner/dynamics"])
def test_every_planner_component_option_validates(tiny, group):
    for option in sorted((CONF_DIR / group).glob("*.yaml")):
        validate(tiny("plan_eval", f"{group}={option.stem}"))


@pytest.mark.parametrize("name", sorted(p.stem for p in (CONF_DIR / "configuration").glob("*.yaml")))
def test_every_named_configuration_composes_validates_and_is_labelled(tiny, name):
    """conf/configuration/<name>.yaml: plan_eval overrides under a name the reports group runs by;
    `default` is plan_eval's own composition with nothing changed."""
    app = validate(tiny("plan_eval", f"+configuration={name}"))
    assert app.configuration == name
    if name == "default":
        plain = validate(tiny("plan_eval"))
        assert plain.configuration is None and {**vars(plain), "configuration": name} == vars(app)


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
    assert (app.h, planner["optimizer"]["horizon"], planner["cost"]["tail_steps"], planner["optimizer"]["constant_candidates"]) == (10, 10, 10, True)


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
    assert both.scenario.traffic_vehicles == 8 and both.h == 10 and both.planner["cost"]["tail_steps"] == 10


EXPERIMENTS = sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml"))
PLANNER_EXPERIMENTS = [e for e in EXPERIMENTS if e not in ("hard", "tune_cost", "paper_sweep") and not e.startswith("peer_")]
# (the peers' experiments name a saved policy, which lives under the preset's own models folder)


@pytest.mark.parametrize("experiment", PLANNER_EXPERIMENTS)
def test_every_planner_experiment_composes_with_the_hard_preset_as_the_planners_benchmark_selects_them(tmp_path, experiment):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        alone = validate(compose("plan_eval", [f"+experiment={experiment}", f"paths.run_dir={tmp_path}"]))
        hard = validate(compose("plan_eval", [f"+experiment=[hard,{experiment}]", f"paths.run_dir={tmp_path}"]))
    assert hard.scenario.traffic_vehicles == 8 and (hard.n, hard.h) == (alone.n, alone.h)
    assert hard.planner == alone.planner


@pytest.mark.parametrize("experiment", [e for e in EXPERIMENTS if e.endswith("_env")])
def test_an_env_experiment_adds_the_envelope_term_to_what_it_names(tmp_path, experiment):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        app = validate(compose("plan_eval", [f"+experiment={experiment}", f"paths.run_dir={tmp_path}"]))
    terms = app.planner["cost"]["terms"]
    assert terms["envelope"]["weight"] > 0
    assert terms["crash"]["predicted"] == (experiment != "paper_env")


def test_the_named_variants_change_only_what_their_names_say(tmp_path):
    from hydra import compose, initialize_config_dir

    def planner_of(*overrides):
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            app = validate(compose("plan_eval", [*overrides, f"paths.run_dir={tmp_path}"]))
        planner = {k: v for k, v in app.planner.items() if k != "name"}
        return planner, app.n, app.h

    assert planner_of("+experiment=paper_search") == planner_of("planner=mpc", "n=30", "h=3")
    assert planner_of("+experiment=long_horizon_cem2_env") == planner_of("planner.optimizer.iterations=2")  # the default, escape
    assert planner_of("+experiment=long_horizon_env") == planner_of("+experiment=long_horizon", "planner.cost.terms.crash.predicted=true",
                                                                    "+planner/cost/terms=envelope")  # fmt: skip


@pytest.mark.parametrize("term", sorted(p.stem for p in (CONF_DIR / "planner" / "cost" / "terms").glob("*.yaml")))
def test_every_cost_term_option_adds_a_valid_term(tiny, term):
    app = validate(tiny("plan_eval", f"+planner/cost/terms={term}"))
    assert term in app.planner["cost"]["terms"]


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["speed=20", "scenario.speed=25"], r"^scenario\.speed: is 25 but speed=20 labels the run; set speed=25 instead"),
        (["n=30", "planner.optimizer.n=5"], r"^planner\.optimizer\.n: is 5 but n=30 labels the run; set n=5 instead"),
        (["h=10", "planner.optimizer.horizon=4"], r"^planner\.optimizer\.horizon: is 4 but h=10 labels the run"),
    ],
)
def test_a_run_is_labelled_by_what_it_runs(tiny, overrides, message):
    with pytest.raises(ConfigError, match=message):
        validate(tiny("plan_eval", *overrides))
    assert validate(tiny("plan_eval", "speed=25", "n=5", "h=4")).scenario.speed == 25


def test_config_group_overrides_pass_the_early_key_check_nested_ones_too():
    from pipeline.config import unknown_override

    groups = ["planner=cem", "planner/dynamics=known_ego", "planner/optimizer=cem", "planner/cost/terms@planner.cost.terms.e=envelope"]
    assert unknown_override(groups) is None
    assert unknown_override(["planer/dynamics=known_ego"]).startswith("planer/dynamics: unknown key")


def test_an_unknown_key_is_told_the_nearest_valid_one_or_all_of_them():
    assert did_you_mean("epoch", ["epochs", "lr"], "predictor.") == "; did you mean `predictor.epochs`?"
    assert did_you_mean("zzz", ["lr", "epochs"]) == "; valid keys here: ['epochs', 'lr']"
