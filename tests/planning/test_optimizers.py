"""The optimizers' contract (`optimize(obj_fun, x0)`, `reset()`) and each optimizer's own behaviour."""

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from pipeline import components
from pipeline.planning.optimizers import constant_sequences
from pipeline.sim.actions import KEEP
from tests.conftest import CONF_DIR
from tests.planning.helpers import H, ITERATIVE, OPTIMIZERS, Recorder, cem, non_keep_count, registered, rs, scored_rows


@pytest.mark.parametrize(
    "make",
    [
        lambda rng, cc: rs(7, H, rng, constant_candidates=cc),
        lambda rng, cc: cem(7, H, rng, iterations=3, constant_candidates=cc),
    ],
    ids=["random_shooting", "cem"],
)
@pytest.mark.parametrize("constant_candidates", [False, True])
def test_optimizers_respect_the_contract(make, constant_candidates):
    obj = Recorder(lambda a: np.random.default_rng(1).random(len(a)))
    best = make(np.random.default_rng(0), constant_candidates).optimize(obj)
    assert best.shape == (H,)
    assert np.issubdtype(best.dtype, np.integer)
    assert np.all((best >= 0) & (best < 9))
    assert obj.batches
    for i, batch in enumerate(obj.batches):
        assert batch.ndim == 2 and batch.shape[1] == H
        assert np.issubdtype(batch.dtype, np.integer)
        assert batch.min() >= 0 and batch.max() < 9
        extra = 9 if constant_candidates and i == 0 else 0
        assert len(batch) == 7 + extra
    # the returned sequence was one of the scored ones
    assert any((batch == best).all(axis=1).any() for batch in obj.batches)


def test_constant_sequences():
    seqs = constant_sequences(3)
    assert seqs.shape == (9, 3)
    np.testing.assert_array_equal(seqs[:, 0], np.arange(9))
    assert (seqs == seqs[:, :1]).all()


def test_random_shooting_returns_the_argmin_of_the_scored_batch():
    obj = Recorder(lambda a: np.random.default_rng(5).permutation(len(a)).astype(float))
    best = rs(20, H, np.random.default_rng(0)).optimize(obj)
    (batch,) = obj.batches
    np.testing.assert_array_equal(best, batch[int(np.argmin(obj.fn(batch)))])


def test_random_shooting_finds_keep_keep_among_the_constant_candidates():
    # cost = number of non-keep actions: 0 only for keep/keep held the whole horizon, which
    # the constant candidates contain; uniform sampling would need (1/9)^8 luck
    for seed in range(3):
        best = rs(10, 8, np.random.default_rng(seed), constant_candidates=True).optimize(non_keep_count)
        np.testing.assert_array_equal(best, np.full(8, KEEP))
    best = rs(10, 8, np.random.default_rng(0)).optimize(non_keep_count)
    assert non_keep_count(best[None])[0] > 0  # without them it is not found


def test_random_shooting_is_reproducible_from_its_rng():
    obj = lambda a: (a * np.arange(1, H + 1)).sum(axis=1).astype(float)  # noqa: E731
    a = rs(15, H, np.random.default_rng(42)).optimize(obj)
    b = rs(15, H, np.random.default_rng(42)).optimize(obj)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cem_converges_to_the_best_sequence_of_a_separable_objective(seed):
    target = np.array([2, 7, 0, 5, 8, 3])
    obj = Recorder(lambda a: (np.asarray(a) != target).sum(axis=1).astype(float))
    best = cem(90, len(target), np.random.default_rng(seed), iterations=6).optimize(obj)
    np.testing.assert_array_equal(best, target)
    # the first (uniform) batch does not contain it (9^6 sequences): CEM's refits found it
    first_batch_best = obj.fn(obj.batches[0]).min()
    assert first_batch_best > 0


def test_cem_keeps_the_best_sequence_seen_across_iterations():
    # costs that get worse every call: the best is in the first batch and must be kept
    calls = []

    def obj(a):
        calls.append(len(calls))
        return non_keep_count(a) + 100.0 * len(calls)

    rec = Recorder(obj)
    best = cem(20, H, np.random.default_rng(0), iterations=4).optimize(rec)
    first = rec.batches[0]
    np.testing.assert_array_equal(best, first[int(np.argmin(non_keep_count(first)))])


def test_cem_refits_towards_the_elite():
    # objective that prefers action 6 everywhere: later batches sample it much more often
    obj = Recorder(lambda a: (np.asarray(a) != 6).sum(axis=1).astype(float))
    cem(90, 5, np.random.default_rng(0), iterations=3, alpha=0.1).optimize(obj)
    share = [float((b == 6).mean()) for b in obj.batches]
    assert share[0] < 0.2 and share[0] < share[1] < share[2] and share[2] > 0.4


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_every_registered_optimizer_keeps_its_best_and_is_reproducible(name):
    obj = Recorder(non_keep_count)
    best = registered(name, 12, H, np.random.default_rng(3)).optimize(obj)
    scored = np.concatenate(obj.batches)
    assert non_keep_count(best[None])[0] == non_keep_count(scored).min()  # the best it scored
    again = registered(name, 12, H, np.random.default_rng(3)).optimize(non_keep_count)
    np.testing.assert_array_equal(best, again)  # same seed, same plan


@pytest.mark.parametrize("name", ITERATIVE)
@pytest.mark.parametrize("seed", range(5))
def test_every_iterative_optimizer_finds_the_optimum_of_a_toy_objective(name, seed):
    """A piecewise-constant optimum (as an escape is: swerve, then hold) among 9^6 sequences,
    found from 90 samples an iteration (uniform sampling of the same budget: p ~ 1e-3)."""
    target = np.array([6, 6, 6, 2, 2, 2])
    best = registered(name, 90, len(target), np.random.default_rng(seed), iterations=6).optimize(
        lambda a: (np.asarray(a) != target).sum(axis=1).astype(float)
    )
    np.testing.assert_array_equal(best, target)


def test_icem_and_mppi_carry_their_distributions_to_the_next_decision_until_reset():
    target = np.array([6, 6, 6, 2, 2, 2])
    obj = lambda a: (np.asarray(a) != target).sum(axis=1).astype(float)  # noqa: E731
    for name in ("icem", "mppi"):
        opt = registered(name, 90, len(target), np.random.default_rng(0), iterations=6)
        opt.optimize(obj)
        first = Recorder(obj)
        opt.optimize(first)  # warm: the first batch already leans towards the shifted target
        warm = float((first.batches[0][:, :2] == 6).mean())
        opt.reset()
        cold = Recorder(obj)
        opt.optimize(cold)
        assert warm > 0.4 and float((cold.batches[0][:, :2] == 6).mean()) < 0.25, name


def test_icem_scores_no_sequence_twice_in_a_decision_and_never_more_than_without_distinct():
    # a peaked warm start (one elite of 8) would make most samples repeat the previous plan
    target = np.array([6, 6, 2])
    obj = lambda a: (np.asarray(a) != target).sum(axis=1).astype(float)  # noqa: E731
    counts = {}
    for distinct in (True, False):
        opt = registered("icem", 8, 3, np.random.default_rng(1), iterations=2, constant_candidates=True, distinct=distinct)
        repeats, evaluations = 0, 0
        for _ in range(20):  # decisions, each warm-started from the last
            rec = Recorder(obj)
            best = opt.optimize(rec, x0=np.array([6, 2, KEEP]))
            rows = scored_rows(rec)
            repeats, evaluations = repeats + len(rows) - len(set(rows)), evaluations + len(rows)
            assert obj(best[None])[0] == min(obj(b).min() for b in rec.batches)  # the best it scored
        counts[distinct] = repeats, evaluations
    assert counts[True][0] == 0
    assert counts[False][0] > counts[False][1] // 3  # the waste it removes
    assert counts[True][1] <= counts[False][1]


def test_icem_scores_each_sequence_once_when_the_horizon_has_fewer_than_asked():
    rec = Recorder(lambda a: np.abs(np.asarray(a)[:, 0] - 4.0))
    best = registered("icem", 20, 1, np.random.default_rng(0), iterations=3).optimize(rec)
    rows = scored_rows(rec)
    assert sorted(rows) == sorted(np.arange(9, dtype=np.int64).reshape(9, 1)[i].tobytes() for i in range(9))
    assert best.tolist() == [4]


def test_icem_keeps_the_costs_of_the_elites_it_carries_within_a_decision():
    # iteration 2's population holds iteration 1's kept elites: looked up, not sent again
    rec = Recorder(non_keep_count)
    registered("icem", 10, H, np.random.default_rng(2), iterations=3, keep_elites=1.0).optimize(rec)
    rows = scored_rows(rec)
    assert len(rec.batches) == 3 and len(rows) == len(set(rows))


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_every_registered_optimizer_scores_the_initial_guess_it_is_given(name):
    # the unique optimum is a sequence uniform sampling essentially never proposes (9^-8):
    # given as x0 it is scored and returned; without it, not found
    target = np.array([0, 8, 0, 8, 0, 8, 0, 8])
    obj = lambda a: (np.asarray(a) != target).sum(axis=1).astype(float)  # noqa: E731
    opt = registered(name, 10, len(target), np.random.default_rng(0))
    np.testing.assert_array_equal(opt.optimize(obj, x0=target), target)
    opt.reset()
    assert obj(opt.optimize(obj)[None])[0] > 0



def test_icem_short_plan_scores_under_a_third_of_short_plans_random_shooting():
    """The experiment's iCEM scores at most a third of the sequences x steps that short_plan's
    random shooting (n=30 + the 9 hold-one-action sequences) scores per decision, over
    warm-started decisions (the agent passes no x0)."""
    per_decision = {}
    for experiment in ("short_plan", "icem_short_plan"):
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose("plan_eval", [f"+experiment={experiment}", "paths.run_dir=/tmp/unused"])
        node = OmegaConf.to_container(cfg.planner.optimizer, resolve=True)
        opt = components.build(node, "planner.optimizer", {"rng": lambda: np.random.default_rng(0)})
        steps = cfg.h + cfg.planner.cost.tail_steps
        rows = []
        for decision in range(20):
            target = np.array([(decision + k) % 9 for k in range(cfg.h)])  # the cheapest plan moves each decision
            rec = Recorder(lambda a, t=target: (np.asarray(a) != t).sum(axis=1).astype(float))
            opt.optimize(rec)
            rows.append(len(scored_rows(rec)) * steps)
        per_decision[experiment] = np.mean(rows)
    assert per_decision["short_plan"] == (30 + 9) * 16  # 624
    assert per_decision["icem_short_plan"] <= per_decision["short_plan"] / 3


def _floored(fn, floor):
    """A recording objective that declares its `floor`, as `Objective.of` does."""
    rec = Recorder(fn)
    rec.floor = floor
    return rec


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cem_stops_scoring_at_the_objectives_floor_with_the_full_searchs_plan_and_random_stream(seed):
    # keep/keep (a hold-one-action candidate) costs 0, the floor: the first iteration finds it
    def cost(a):
        return non_keep_count(a) + 0.01 * np.abs(np.asarray(a) - KEEP).sum(axis=1)

    runs = {}
    for label, floor in (("floored", 0.0), ("plain", None)):
        rng = np.random.default_rng(seed)
        rec = Recorder(cost) if floor is None else _floored(cost, floor)
        plan = cem(20, H, rng, iterations=3, constant_candidates=True).optimize(rec)
        runs[label] = (plan, len(rec.batches), rng.random(4))
    (plan, calls, after), (full_plan, full_calls, full_after) = runs["floored"], runs["plain"]
    np.testing.assert_array_equal(plan, full_plan)
    np.testing.assert_array_equal(plan, np.full(H, KEEP))
    assert (calls, full_calls) == (1, 3)
    np.testing.assert_array_equal(after, full_after)  # the skipped iterations drew their samples all the same


def test_cem_scores_every_iteration_while_its_best_is_above_the_floor():
    rec = _floored(lambda a: 1.0 + non_keep_count(a), 0.0)  # nothing reaches 0
    cem(20, H, np.random.default_rng(0), iterations=4, constant_candidates=True).optimize(rec)
    assert len(rec.batches) == 4
