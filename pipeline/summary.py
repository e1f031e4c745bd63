"""Print what the DVC pipeline produced: success rates, prediction errors, where to look.

    python -m pipeline.summary
"""

from __future__ import annotations

import json

from pipeline.config import REPO_ROOT

DVC_DIR = REPO_ROOT / "outputs" / "dvc"


def _load(stage: str) -> dict:
    """A stage's numbers (metrics.json), timings (timing.json) and strings (run_info.json), merged."""
    out = {}
    for name in ("metrics.json", "timing.json", "run_info.json"):
        path = DVC_DIR / stage / name
        if path.exists():
            out.update(json.loads(path.read_text()))
    return out


def main() -> None:
    train, ev, rt, ev2 = (_load(s) for s in ("train_predictors", "plan_eval", "retrain", "plan_eval_retrained"))
    if not ev:
        raise SystemExit(f"no results under {DVC_DIR}: run `dvc repro` first")
    print("\n=== crash avoidance: results ===")
    if train:
        print(f"predictor {train['predictor']}: 1-step position RMSE CAV {train['cav_pos_rmse_1step_m']:.4f} m, "
              f"HDV {train['hdv_pos_rmse_1step_m']:.4f} m")  # fmt: skip
    print(f"success rate (plan_eval, {ev['episodes']} episodes): {ev['success_rate']:.0%}   "
          f"decision time p50 {ev['decision_ms_p50']:.2f} ms, p99 {ev['decision_ms_p99']:.2f} ms")  # fmt: skip
    if rt:
        print(f"after retraining on the planning experience: {rt['success_rate_before']:.0%} -> {rt['success_rate_after']:.0%} "
              f"on the same seeds; CAV 1-step RMSE {rt['before_cav_pos_rmse_1step_m']:.4f} -> {rt['after_cav_pos_rmse_1step_m']:.4f} m")  # fmt: skip
    if ev2:
        print(f"success rate with the retrained model (plan_eval_retrained): {ev2['success_rate']:.0%}")
    print("\nwhere to look:")
    print(f"  metrics and figures:  {DVC_DIR}/<stage>/  (training_curves.png, prediction_examples.png)")
    print(f"  models:               {REPO_ROOT / 'outputs' / 'models'}/")
    print(f"  buffers:              {REPO_ROOT / 'data'}/")
    print(f"  MLflow runs:          mlflow ui --backend-store-uri sqlite:///{REPO_ROOT / 'outputs' / 'mlflow.db'} --host 127.0.0.1")
    print("  the paper's grid:     python -m stages.plan_eval -m +experiment=paper_sweep && python -m stages.report")


if __name__ == "__main__":
    main()
