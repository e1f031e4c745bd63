"""The aggregate statistics match rliable's definitions (which call scipy: trim_mean for the
IQM, Mann-Whitney U for the probability of improvement) and its stratified resampling."""

import numpy as np
import pytest
from scipy import stats

from pipeline import aggregate


@pytest.mark.parametrize("shape", [(1, 1), (3, 6), (5, 7), (10, 3), (2, 9)])
def test_the_iqm_is_scipys_25_percent_trimmed_mean_of_all_scores(shape):
    scores = np.random.default_rng(sum(shape)).random(shape)
    assert aggregate.iqm(scores) == pytest.approx(stats.trim_mean(scores, proportiontocut=0.25, axis=None))


def test_the_iqm_ignores_the_outer_quartiles():
    scores = np.array([[0.0, 0.5, 0.5, 1.0], [0.5, 0.5, 0.5, 100.0]])
    assert aggregate.iqm(scores) == 0.5


@pytest.mark.parametrize("runs_x, runs_y", [(3, 3), (1, 3), (5, 2)])
def test_the_probability_of_improvement_is_the_mann_whitney_u_over_pairs_averaged_over_tasks(runs_x, runs_y):
    rng = np.random.default_rng(runs_x * 10 + runs_y)
    x = rng.integers(0, 5, size=(runs_x, 6)) / 4  # ties are common among success rates
    y = rng.integers(0, 5, size=(runs_y, 6)) / 4
    expected = np.mean([stats.mannwhitneyu(x[:, m], y[:, m], alternative="greater").statistic / (runs_x * runs_y) for m in range(6)])
    assert aggregate.probability_of_improvement(x, y) == pytest.approx(expected)


def test_probability_of_improvement_edge_cases():
    a = np.array([[0.2, 0.9]])
    assert aggregate.probability_of_improvement(a, a) == 0.5
    assert aggregate.probability_of_improvement(a + 0.05, a) == 1.0
    assert aggregate.probability_of_improvement(a, a + 0.05) == 0.0
    with pytest.raises(ValueError, match="same tasks"):
        aggregate.probability_of_improvement(a, np.zeros((1, 3)))


def test_a_stratified_resample_draws_each_entry_from_its_own_task_and_a_random_run():
    scores = np.arange(4)[:, None] * 1.0 + 10 * np.arange(5)[None, :]  # run r, task m -> 10 m + r
    rng = np.random.default_rng(0)
    mixed_rows = 0
    for _ in range(50):
        draw = aggregate.resample(scores, rng)
        assert draw.shape == scores.shape
        assert ((draw // 10) == np.arange(5)[None, :]).all()  # every entry stays in its task
        mixed_rows += int(((draw % 10) != (draw[:, :1] % 10)).any())
    assert mixed_rows > 40  # entries are drawn one by one (not whole runs), as rliable does


def test_the_bootstrap_interval_holds_the_point_and_is_a_point_with_one_run():
    rng = np.random.default_rng(1)
    scores = rng.random((5, 6))
    point, low, high = aggregate.stratified_bootstrap(scores, aggregate.iqm, rng, reps=500)
    assert low <= point <= high and low < high
    one = scores[:1]
    assert aggregate.stratified_bootstrap(one, aggregate.iqm, rng, reps=50) == (aggregate.iqm(one),) * 3


def test_the_bootstrap_interval_covers_the_true_mean_about_as_often_as_it_says():
    rng = np.random.default_rng(2)
    hits = 0
    for _ in range(200):
        scores = rng.normal(0.5, 0.1, size=(10, 4))
        _, low, high = aggregate.stratified_bootstrap(scores, lambda s: float(s.mean()), rng, reps=300)
        hits += low <= 0.5 <= high
    assert 0.88 <= hits / 200 <= 0.99


def test_the_performance_profile_is_the_share_of_scores_above_each_threshold():
    scores = np.array([[0.0, 0.5], [0.75, 1.0]])
    taus = [-0.1, 0.0, 0.5, 0.9, 1.0]
    assert aggregate.run_score_distribution(scores, taus).tolist() == [1.0, 0.75, 0.5, 0.25, 0.0]
    profile, low, high = aggregate.performance_profile(scores, taus, np.random.default_rng(0), reps=200)
    assert profile.tolist() == [1.0, 0.75, 0.5, 0.25, 0.0]
    assert (low <= profile).all() and (profile <= high).all() and (np.diff(profile) <= 0).all()


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((0, 2)), np.array([[np.nan]])])
def test_malformed_scores_are_refused(bad):
    with pytest.raises(ValueError, match="scores"):
        aggregate.iqm(bad)
