"""The peers report: the main job's env steps counted from its dvc.yaml and DVC metrics, episodes
read back from experience buffers, paired tests on the same episodes, the 100x target, the
crossover, and the whole page built from tracked runs alone."""

import json
import re
import shutil
import sys
from pathlib import Path

import pandas as pd
import pytest

from pipeline.reporting import peers as rp
from pipeline.stats import mcnemar_exact

REPO = Path(__file__).resolve().parents[2]
METRICS = {
    "warmup_collect": {"transitions_cav": 100, "episodes": 5},
    "train_predictors": {},
    "plan_eval": {"decisions": 40, "episodes": 2},
    "retrain": {"merged_episodes": 7},
    "plan_eval_retrained": {"decisions": 55, "episodes": 2},
}


def fake_main_job(root: Path, pair: Path | None = None, **changes) -> Path:
    """A checkout with the real dvc.yaml and made-up DVC metrics (and the final pair's manifest)."""
    root.mkdir(parents=True, exist_ok=True)
    shutil.copy(REPO / "dvc.yaml", root / "dvc.yaml")
    for stage, metrics in METRICS.items():
        (root / "outputs" / "dvc" / stage).mkdir(parents=True, exist_ok=True)
        (root / "outputs" / "dvc" / stage / "metrics.json").write_text(json.dumps({**metrics, **changes.get(stage, {})}))
    from pipeline.data.buffer import write_buffer

    scenario = {"scenario": {"family": "mixed", "traffic_vehicles": 0}}
    write_buffer(frame_of_one_episode(), root / "data" / "warmup.parquet", config=scenario)
    write_buffer(collected_episodes(), root / "data" / "dvc-experience" / "retrain" / "round-1-v25.parquet", config=scenario)
    final = root / "outputs" / "models" / "fcn-retrained"
    if pair is not None:
        shutil.copytree(pair, final)
    else:
        final.mkdir(parents=True)
        (final / "manifest.json").write_text(json.dumps({"pair_id": "abc", "kind": "linreg"}))
    return root


def buffer_row(episode=0, step=0, action=-1, role="cav") -> dict:
    from pipeline.data.buffer import COLUMNS

    return {c: 0.0 for c in COLUMNS} | {"episode": episode, "seed": 1 + episode, "family": "cut_in", "speed": 20.0, "step": step,
                                        "vehicle_id": int(role != "cav"), "role": role, "action": action, "collision": "",
                                        "scenario_params": "{}"}  # fmt: skip


def frame_of_one_episode() -> pd.DataFrame:
    return pd.DataFrame([buffer_row()])


def collected_episodes() -> pd.DataFrame:
    """What a retrain round collected: 2 episodes, 3 CAV transitions (a first observation is none,
    nor is an HDV's row)."""
    rows = [buffer_row(0, 0), buffer_row(0, 0, role="lead"), buffer_row(0, 1, 3), buffer_row(0, 1, 3, role="lead"),
            buffer_row(0, 2, 4), buffer_row(1, 0), buffer_row(1, 1, 5)]  # fmt: skip
    return pd.DataFrame(rows)


def test_the_main_jobs_env_steps_are_its_warmup_and_the_experience_its_retrain_rounds_collected(tmp_path):
    job = rp.main_job(fake_main_job(tmp_path / "job"))
    assert job.env_steps == 100 + 3  # the plan_eval stages' decisions are evaluations, never learned from
    assert job.parts == {"warmup": 100, "retrain rounds": 3, "folder": str(tmp_path / "job" / "outputs/models/fcn-retrained"), "kind": "linreg"}
    assert job.model_id == "abc" and job.name == rp.MODEL_BASED and job.preset == "mixed"


def test_a_main_job_whose_retrain_merged_other_episodes_is_refused(tmp_path):
    with pytest.raises(rp.PeerReportError, match="merged 9 episodes.*hold 7"):
        rp.main_job(fake_main_job(tmp_path / "job", retrain={"merged_episodes": 9}))


def test_a_main_job_that_never_ran_is_named_with_the_command(tmp_path):
    root = fake_main_job(tmp_path / "job")
    (root / "outputs" / "dvc" / "warmup_collect" / "metrics.json").unlink()
    with pytest.raises(rp.PeerReportError, match="warmup_collect.*bash scripts/main.sh"):
        rp.main_job(root)


def test_episode_outcomes_read_each_episodes_seed_family_and_collision():
    frame = pd.DataFrame({
        "episode": [0, 0, 0, 1, 1], "step": [0, 1, 2, 0, 1], "seed": [7, 7, 7, 9, 9], "family": ["cut_in"] * 3 + ["drift"] * 2,
        "collision": ["", "", "", "", "road_edge"],
    })  # fmt: skip
    out = rp.episode_outcomes(frame)
    assert out.to_dict("records") == [{"seed": 7, "family": "cut_in", "success": True, "collision": ""},
                                      {"seed": 9, "family": "drift", "success": False, "collision": "road_edge"}]  # fmt: skip


def evaluation(successes: list[bool], model_id="m", families=None):
    seeds = range(100, 100 + len(successes))
    families = families or ["a", "b"]
    return rp.Evaluation("run-" + model_id, 25.0, 1, len(successes), "mixed", dict(zip(seeds, successes)),
                         {s: families[i % len(families)] for i, s in enumerate(seeds)}, model_id)  # fmt: skip


def agent(name, steps, successes, seed=0):
    return rp.Agent(name, steps, steps, seed, "mixed", f"{name}-{steps}-{seed}", evaluation=evaluation(successes, f"{name}-{steps}-{seed}"))


def test_the_target_pairs_the_model_based_model_with_every_peer_within_100x_and_names_the_best():
    mb = agent(rp.MODEL_BASED, 1_000, [True] * 6 + [False] * 4)
    small = agent("ppo/sparse", 10_000, [False] * 10)
    within = agent("ppo/sparse", 100_000, [True] * 4 + [False] * 2 + [True] * 4)  # wins 4 the model-based loses, loses 2 it wins
    beyond = agent("ppo/sparse", 1_000_000, [True] * 10)
    t = rp.target(mb, [small, within, beyond])
    assert t["limit"] == 100_000 and {r["agent"].env_steps for r in t["rows"]} == {10_000, 100_000}
    best = t["best"]
    assert best["agent"] is within and (best["only_a"], best["only_b"]) == (2, 4) and best["p"] == mcnemar_exact(2, 4)
    assert best["points"] == pytest.approx(-20.0)
    assert [r["agent"] for r in t["beyond"]] == [beyond] and t["beyond"][0]["points"] == pytest.approx(-40.0)


def test_peers_beyond_the_limit_are_paired_apart_and_named_outside_the_target():
    sys.path.insert(0, str(REPO))
    from benchmarks import peers as bench

    mb = agent(rp.MODEL_BASED, 1_000, [True] * 30 + [False] * 10)
    short = agent("ppo/sparse", 10_000, [False] * 40)
    beyond = agent("ppo/sparse", 104_700, [False] * 40)  # just over 100x: not the target's, still shown
    lines, verdict = bench.target_section(mb, [short, beyond])
    assert verdict.startswith("NOT CHECKED (peers were trained with at most 10,000 env steps")
    head, tail = lines.split("more than 100x its env steps (outside the target)")
    assert "| ppo/sparse | 104,700 |" not in head and "| ppo/sparse | 104,700 | 0 | 104,700 | 0.0% | 30 | 0 | +75.0 |" in tail


def test_unpaired_evaluations_are_refused():
    a, b = evaluation([True, False]), evaluation([True, False, True])
    with pytest.raises(rp.PeerReportError, match="same episodes"):
        rp.paired(a, b)


def test_the_crossover_is_where_the_pooled_success_passes_the_model_based_rate():
    rows = [{"preset": "mixed", "agent": "ppo/sparse", "env_steps": s, "success": r} for s, r in ((1e4, 0.0), (1e5, 0.5), (1e6, 0.9))]
    rows += [{"preset": "mixed", "agent": "dqn/sparse", "env_steps": s, "success": 0.1} for s in (1e4, 1e5)]
    c = rp.crossover(rows, 0.25)
    ppo = c[("mixed", "ppo/sparse")]
    assert ppo["below"]["env_steps"] == 1e4 and ppo["above"]["env_steps"] == 1e5
    assert ppo["env_steps"] == pytest.approx(10 ** 4.5)  # halfway in log steps
    assert c[("mixed", "dqn/sparse")]["above"] is None and c[("mixed", "dqn/sparse")]["env_steps"] is None
    assert rp.crossover(rows, -1.0)[("mixed", "ppo/sparse")]["below"] is None  # above from the smallest budget


def test_presets_are_named_from_the_recorded_scenario():
    assert rp.preset_of({"family": "mixed", "traffic_vehicles": 0, "sensor_noise_pos_m": 0.0, "sensor_noise_vel_mps": 0.0}) == "mixed"
    assert rp.preset_of({"family": "mixed", "traffic_vehicles": 8, "sensor_noise_pos_m": 0.2, "sensor_noise_vel_mps": 0.2}) == "hard"
    assert rp.preset_of({"family": "cut_in", "traffic_vehicles": 0}).startswith("family=cut_in")


def test_the_page_is_built_from_tracked_runs_alone(tiny, trained, monkeypatch):
    """Train two tiny peers and evaluate them and a predictor pair (standing in for the main
    job's final model) on the same 4 episodes, all tracked; the report finds them, pairs them and
    writes the page with its header and figures."""
    from stages import plan_eval, train_peer
    from tests.peers.test_train_peer import TINY

    tmp_path = trained
    protocol = ["speed=25", "seed=1", "episodes=4"]
    for seed in (0, 1):
        train_peer.run(tiny("train_peer", *TINY["ppo"], "speed=25", f"seed={seed}", tracking=True, run=f"train{seed}"))
        plan_eval.run(tiny("plan_eval", "planner=sb3", *TINY["ppo"][:2], f"peer.seed={seed}", *protocol, tracking=True, run=f"eval{seed}"))
    train_peer.run(tiny("train_peer", *TINY["ppo"], "speed=25", "seed=1", tracking=True, run="train1-again"))  # the same seed trained again
    pair = tmp_path / "outputs" / "models" / "linreg"
    job = fake_main_job(tmp_path / "job", pair=pair, retrain={"merged_episodes": 7})
    plan_eval.run(tiny("plan_eval", f"predictor.artifact={job}/outputs/models/fcn-retrained", "n=5", "h=2", *protocol, tracking=True, run="mb"))
    sys.path.insert(0, str(REPO))
    from benchmarks import peers as bench

    out = tmp_path / "results"
    bench.main(["--main-job", str(job), "--tracking-uri", f"sqlite:///{tmp_path}/outputs/mlflow.db", "--out-dir", str(out),
                "--speed", "25", "--seed", "1", "--episodes", "4"])  # fmt: skip
    page = (out / "peers.md").read_text()
    assert page.startswith("# Model-free peers against the model-based pipeline\n\n- Generated by: `python -m benchmarks.peers")
    assert "| mixed | ppo/sparse | 128 | 128 | 2 |" in page  # one row, both training seeds (seed 1's two runs counted once)
    assert "learned from **103 env steps**: 100 (warmup) + 3 (retrain rounds)" in page
    assert "| ppo/sparse | 128 | 0 | 128 |" in page and "| ppo/sparse | 128 | 1 | 128 |" in page  # each paired with it
    assert re.search(r"^- NOT CHECKED \(peers were trained with at most 128 env steps, 1.2x, not 100x\): the model-based method \(\d+\.\d% at 103 env steps\) against the best peer", page, re.M)
    assert (out / "peers_success_vs_steps.png").stat().st_size > 10_000 and (out / "peers_profiles_mixed.png").is_file()


def test_the_verdict_says_met_only_for_a_win_at_p_below_001():
    sys.path.insert(0, str(REPO))
    from benchmarks import peers as bench

    mb = agent(rp.MODEL_BASED, 1_000, [True] * 30 + [False] * 10)
    loser = agent("dqn/sparse", 50_000, [False] * 40)
    assert bench.target_section(mb, [loser])[1].startswith("MET: ")
    short = agent("dqn/sparse", 10_000, [False] * 40)  # a win, but against peers with only 10x its experience
    assert bench.target_section(mb, [short])[1].startswith("NOT CHECKED (peers were trained with at most 10,000 env steps, 10.0x, not 100x): ")
    close = agent("dqn/sparse", 50_000, [True] * 26 + [False] * 14)  # 4 discordant: p = 0.125
    assert bench.target_section(mb, [close])[1].startswith("MISSED: ")
    assert "p = 0.12" in bench.target_section(mb, [close])[1]
    assert bench.target_section(mb, [agent("ppo/ttc", 500_000, [True] * 40)])[1].startswith("no peer was trained")
