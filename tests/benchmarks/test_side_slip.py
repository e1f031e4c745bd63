"""benchmarks/side_slip.py: the replay of a plan_eval buffer ends as the episodes did, and its
peak side slip is the one plan_eval measured live."""

import pytest

from benchmarks import side_slip
from stages import plan_eval


def test_replay_reproduces_the_episodes_and_their_side_slip(tiny, capsys):
    m = plan_eval.run(tiny("plan_eval", "planner=oracle", "n=4", "h=3", "episodes=3", "speed=25"))
    table = side_slip.replay(m["experience"])
    assert len(table) == 3
    assert (table["recorded"] == table["replayed"]).all()
    assert table["peak_side_slip_rad"].max() == pytest.approx(m["cav_peak_side_slip_rad"], abs=1e-12)
    assert table["peak_side_slip_rad"].max() > 0  # the oracle steers: a real figure, not a default
    assert int((table["peak_side_slip_rad"] > side_slip.SPIN_SIDE_SLIP_RAD).sum()) == m["cav_spin_episodes"]
    assert side_slip.main([m["experience"]]) == 0
    out = capsys.readouterr().out
    assert "3 episodes, replay ends as recorded in 3" in out and "failures that spun" in out


def test_a_bad_threshold_is_refused(capsys):
    with pytest.raises(SystemExit):
        side_slip.main(["x.parquet", "--threshold", "0"])
    assert "--threshold: must be positive" in capsys.readouterr().err
