"""benchmarks/calibration.py: the escape search split into seed chunks is merged back into the
right cells, in seed order."""

from benchmarks import calibration
from pipeline.planning import search


def test_chunked_escape_search_is_merged_back_per_cell(monkeypatch):
    delays = set()

    def fake_escapes(env, seed, reactive_delay_s=None):  # side_left fails seeds 1 and 4, cut_in seed 3
        delays.add(reactive_delay_s)
        return seed not in ({1, 4} if env.family_name == "side_left" else {3})

    real_env = search.CrashImminentEnv

    def env_of(config):
        env = real_env(config=config)
        env.family_name = config["family"]
        return env

    monkeypatch.setattr(search, "escapes", fake_escapes)
    monkeypatch.setattr(search, "CrashImminentEnv", lambda config: env_of(config))
    rows = calibration.cells([("side_left", 20), ("cut_in", 20)], n_seeds=5, jobs=1, chunk=2)
    assert [(r["family"], r["speed"]) for r in rows] == [("side_left", 20), ("cut_in", 20)]
    assert rows[0]["escape_failed_seeds"] == [1, 4] and rows[0]["escape_rate"] == 0.6
    assert rows[1]["escape_failed_seeds"] == [3] and rows[1]["escape_rate"] == 0.8
    assert all(r["keep_crash_rate"] == 1.0 and r["escape_seeds"] == 5 for r in rows)
    assert delays == {None} and all(r["reactive_delay_s"] is None for r in rows)
    reactive = calibration.cells([("cut_in", 20)], n_seeds=2, jobs=1, chunk=2, reactive_delay_s=0.5)
    assert delays == {None, 0.5} and reactive[0]["reactive_delay_s"] == 0.5  # --reactive reaches every search
