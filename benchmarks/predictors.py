"""Train linreg, fcn and lstm on the same warm-up buffer and print their errors side by side.

    python benchmarks/predictors.py [--episodes 50] [--workdir /tmp/predictor-bench]

1. Times `python -m stages.warmup_collect` (50 episodes) + `python -m stages.train_predictors`
   (linreg) as a user runs them, start-up included (target: < 60 s together).
2. Trains fcn and lstm on that same buffer with their default configs.
Targets: linreg 1-step position RMSE <= 0.05 m for CAV and HDV; fcn and lstm validation MSE
within 2x of linreg's (the ratio column).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.stage_runs import run_stage  # noqa: E402

KEYS = ("cav_val_mse", "hdv_val_mse", "cav_pos_rmse_1step_m", "hdv_pos_rmse_1step_m", "cav_pos_err_10step_m", "hdv_pos_err_10step_m")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--workdir", type=Path, default=None)
    args = parser.parse_args()
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="predictor-bench-"))

    _, t_warm = run_stage("warmup_collect", workdir, "warmup", f"episodes={args.episodes}")
    results, times = {}, {}
    for kind in ("linreg", "fcn", "lstm"):
        results[kind], times[kind] = run_stage("train_predictors", workdir, kind, f"predictor={kind}")
    base = results["linreg"]
    print(f"buffer: {args.episodes} warm-up episodes, {workdir}/data/warmup.parquet")
    header = f"{'predictor':<9}" + "".join(f"{k:>22}" for k in KEYS) + f"{'cav mse/linreg':>16}{'hdv mse/linreg':>16}{'train s':>9}"
    print(header)
    for kind, m in results.items():
        row = f"{kind:<9}" + "".join(f"{m[k]:>22.5f}" for k in KEYS)
        row += f"{m['cav_val_mse'] / base['cav_val_mse']:>16.2f}{m['hdv_val_mse'] / base['hdv_val_mse']:>16.2f}{times[kind]:>9.1f}"
        print(row)
    print(f"\nwarmup_collect ({args.episodes} episodes) + train_predictors (linreg): {t_warm + times['linreg']:.1f} s "
          f"(warm-up {t_warm:.1f} s, training {times['linreg']:.1f} s; target < 60 s)")
    ok = base["cav_pos_rmse_1step_m"] <= 0.05 and base["hdv_pos_rmse_1step_m"] <= 0.05
    print(f"linreg 1-step position RMSE <= 0.05 m for CAV and HDV: {'yes' if ok else 'NO'}")
    for kind in ("fcn", "lstm"):
        r = max(results[kind]["cav_val_mse"] / base["cav_val_mse"], results[kind]["hdv_val_mse"] / base["hdv_val_mse"])
        print(f"{kind} validation MSE within 2x of linreg: {'yes' if r <= 2 else 'NO'} (worst ratio {r:.2f})")


if __name__ == "__main__":
    main()
