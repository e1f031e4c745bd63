import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pipeline.collect import RandomPolicy, run_episodes
from pipeline.data.buffer import (
    COLUMNS,
    BufferFileError,
    buffer_config,
    episode_params,
    read_buffer,
    read_buffers,
    write_buffer,
)
from pipeline.data.recorder import EpisodeRecorder
from pipeline.sim.config import ScenarioConfig
from pipeline.sim.env import CrashImminentEnv


@pytest.fixture(scope="module")
def frame():
    rec = EpisodeRecorder()
    run_episodes(ScenarioConfig(), RandomPolicy(np.random.default_rng(0)), [1, 2, 3], recorder=rec, progress=False)
    return rec.frame()


def test_each_episode_records_what_it_drew(frame, tmp_path):
    """The buffer explains every episode: its `info["scenario_params"]` at reset, read back."""
    path = write_buffer(frame, tmp_path / "b.parquet")
    params = episode_params(read_buffer(path))
    env = CrashImminentEnv(config=ScenarioConfig().to_dict())
    for episode, seed in enumerate([1, 2, 3]):
        assert params[episode] == env.reset(seed=seed)[1]["scenario_params"]
    assert len({p["follower_behind_m"] for p in params.values()}) == 3


def test_recorded_rows_follow_the_schema(frame):
    assert tuple(frame.columns) == COLUMNS
    assert set(frame["role"]) == {"cav", "at_fault", "lead", "follower"}
    cav = frame[frame["role"] == "cav"]
    # the CAV acts on every step but the last; HDVs never
    last = cav.groupby("episode")["step"].transform("max") == cav["step"]
    assert (cav.loc[~last, "action"] >= 0).all() and (cav.loc[last, "action"] == -1).all()
    assert (frame.loc[frame["role"] != "cav", "action"] == -1).all()
    # an episode's collision is recorded on its last step only
    assert (frame.loc[frame["step"] < frame.groupby("episode")["step"].transform("max"), "collision"] == "").all()


def test_round_trip_keeps_values_and_records_config(tmp_path, frame):
    path = write_buffer(frame, tmp_path / "b.parquet", config={"stage": "test", "seed": 3})
    back = read_buffer(path)
    pd.testing.assert_frame_equal(back.astype(frame.dtypes.to_dict()), frame, check_dtype=False)
    assert buffer_config(path) == {"stage": "test", "seed": 3}
    assert not list(tmp_path.glob(".*tmp"))  # no temporary left behind


def test_missing_file_names_it_and_the_stage(tmp_path):
    with pytest.raises(BufferFileError, match=r"nothere\.parquet.*warmup_collect"):
        read_buffer(tmp_path / "nothere.parquet")


def test_truncated_file_is_rejected_with_its_name(tmp_path, frame):
    path = write_buffer(frame, tmp_path / "b.parquet")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(BufferFileError, match=r"b\.parquet.*corrupt"):
        read_buffer(path)


def test_wrong_schema_is_rejected_naming_file_and_column(tmp_path, frame):
    path = tmp_path / "other.parquet"
    pq.write_table(pa.Table.from_pandas(frame.drop(columns=["vx"])), path)
    with pytest.raises(BufferFileError, match=r"other\.parquet.*vx"):
        read_buffer(path)
    bad_type = frame.assign(step=frame["step"].astype("float64"))
    pq.write_table(pa.Table.from_pandas(bad_type), path)
    with pytest.raises(BufferFileError, match=r"other\.parquet.*step"):
        read_buffer(path)


def test_write_refuses_bad_frames_and_leaves_nothing(tmp_path, frame):
    target = tmp_path / "x.parquet"
    with pytest.raises(BufferFileError, match="missing column"):
        write_buffer(frame.drop(columns=["role"]), target)
    with pytest.raises(BufferFileError, match="schema"):
        write_buffer(frame.assign(x="not a number"), target)
    assert list(tmp_path.iterdir()) == []


def test_interrupted_write_leaves_the_old_file_intact(tmp_path, frame, monkeypatch):
    path = write_buffer(frame, tmp_path / "b.parquet")
    before = path.read_bytes()

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(pq, "write_table", boom)
    with pytest.raises(KeyboardInterrupt):
        write_buffer(frame.head(10), path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.parquet"]


def test_read_buffers_renumbers_episodes(tmp_path, frame):
    a = write_buffer(frame, tmp_path / "a.parquet")
    b = write_buffer(frame, tmp_path / "b.parquet")
    both = read_buffers([a, b])
    assert both["episode"].nunique() == 2 * frame["episode"].nunique()


@pytest.mark.parametrize(
    "corrupt, message",
    [
        (lambda df: pd.concat([df, df], ignore_index=True), r"\d+ rows repeat an \(episode, step, vehicle_id\)"),
        (lambda df: df.assign(episode=0), r"(\d+ rows repeat|episode 0 has several scenario_params)"),
        (lambda df: df.assign(scenario_params="not json"), r"scenario_params 'not json' is not a JSON object"),
        (lambda df: df.assign(scenario_params="[1, 2]"), r"scenario_params '\[1, 2\]' is not a JSON object"),
        (lambda df: df[df["step"] != df["step"].min() + 1], r"episode \d+ has missing steps"),
        (lambda df: df.assign(action=np.where(df["role"] == "cav", 99, df["action"]).astype("int16")), r"\d+ rows hold an action outside -1\.\.8 \(e\.g\. 99\)"),
    ],
    ids=["every-row-twice", "episode-ids-repeated", "params-not-json", "params-not-an-object", "a-step-dropped", "an-action-out-of-range"],
)
def test_a_buffer_that_lost_its_integrity_is_refused_naming_the_file(tmp_path, frame, corrupt, message):
    path = write_buffer(corrupt(frame), tmp_path / "bad.parquet")
    with pytest.raises(BufferFileError, match=r"bad\.parquet: " + message):
        read_buffer(path)


def test_experience_of_another_road_sensor_or_family_set_is_not_merged(tmp_path, frame):
    from pipeline.data.buffer import check_same_scenario

    dry = ScenarioConfig(family="lead_brake")
    wet = write_buffer(frame, tmp_path / "wet.parquet", config={"scenario": {"friction_coefficient": 0.6}})
    same = write_buffer(frame, tmp_path / "same.parquet", config={"scenario": {"friction_coefficient": dry.friction_coefficient}})
    check_same_scenario([same], dry)
    with pytest.raises(BufferFileError, match=r"wet\.parquet: recorded with scenario\.friction_coefficient=0\.6.*retrain\.mix=true"):
        check_same_scenario([same, wet], dry)
    cut_in = write_buffer(frame, tmp_path / "cut_in.parquet", config={"stage": "plan_eval", "scenario": {"family": "cut_in"}})
    with pytest.raises(BufferFileError, match=r"cut_in\.parquet: recorded on the families \['cut_in'\], but this run draws \['lead_brake'\]"):
        check_same_scenario([same, cut_in], dry)
    check_same_scenario([same, wet, cut_in], dry, mix=True)  # told to mix


def test_a_warm_up_of_every_family_matches_a_mixed_run(tmp_path, frame):
    from pipeline.data.buffer import check_same_scenario
    from pipeline.sim.families import stochastic_families

    warm = write_buffer(frame, tmp_path / "warm.parquet", config={"stage": "warmup_collect", "warmup": {"families": list(stochastic_families())}})
    check_same_scenario([warm], ScenarioConfig(family="mixed"))
    with pytest.raises(BufferFileError, match=r"warm\.parquet: recorded on the families"):
        check_same_scenario([warm], ScenarioConfig(family="drift"))


@pytest.mark.parametrize(
    "recorded",
    [b"{not json", b"[1, 2]", b'{"scenario": "mixed"}', b'{"warmup": {"families": "cut_in"}}', b'{"warmup": [1]}'],
    ids=["not-json", "a-list", "scenario-not-an-object", "families-a-string", "warmup-not-an-object"],
)
def test_a_recorded_config_that_is_not_one_is_refused_naming_the_file(tmp_path, frame, recorded):
    """The config in a buffer's metadata is data: whatever it holds, reading it gives a
    `BufferFileError` naming the file, never a parse traceback or a string read as families."""
    path = write_buffer(frame, tmp_path / "b.parquet", config={"stage": "warmup_collect"})
    table = pq.read_table(path)
    pq.write_table(table.replace_schema_metadata({**table.schema.metadata, b"pipeline.config": recorded}), path)
    with pytest.raises(BufferFileError, match=r"b\.parquet: the config recorded in its metadata is not"):
        buffer_config(path)
