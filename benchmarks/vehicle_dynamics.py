"""Our single-track dynamics against CommonRoad's single-track drift model, same inputs.

    python -m benchmarks.vehicle_dynamics [--out outputs/vehicle_dynamics.json] [--page NAME [--results-dir docs/results]]

Manoeuvres (`pipeline/sim/manoeuvres.py`, built with the paper's action logic): full braking,
step steer, a single lane change (sine-with-dwell-like), braking in a turn (full braking at
wheel 0.3) and a moderate braking in a turn (half braking at wheel 0.1), at 15, 20 and 25 m/s.
The reference is `vehiclemodels.vehicle_dynamics_std` with the BMW 320i (`parameters_vehicle2`),
RK4 at 1 ms; ours runs at the simulator's 20 Hz with its 3 substeps, with the reference car's
tyre (mu 1.0489 lateral, 1.1739 longitudinal) and fixed 66/34 brake split. Positions are the CoG;
peak accelerations come from the recorded 20 Hz positions (second differences) of each model.
Targets: position error <= 0.3 m after 2 s, peak combined acceleration within 5%. `--page NAME`
publishes the table as docs/results/NAME.md.

The scenario's vehicles differ from this set-up only in the friction model's constants: mu is
`friction_coefficient` in every direction (a friction circle, so |a| <= mu g) and the brake
force is split by axle load (ideal EBD); see `ScenarioConfig.vehicle_params`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pipeline.io import write_text_atomic
from pipeline.reporting.results import RESULTS_DIR, module_command, page_name, write_results_page
from pipeline.sim.manoeuvres import MANOEUVRES, compare, reference_car

SPEEDS_MPS = (15.0, 20.0, 25.0)
TARGET_ERROR_M = 0.3
TARGET_PEAK_REL = 0.05


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("outputs/vehicle_dynamics.json"))
    parser.add_argument("--page", type=page_name, help="publish the table as docs/results/PAGE.md")
    parser.add_argument("--results-dir", type=Path, default=RESULTS_DIR)
    args = parser.parse_args(argv)

    params = reference_car()
    rows = [compare(params, name, speed) for name in MANOEUVRES for speed in SPEEDS_MPS]
    lines = ["| manoeuvre | speed (m/s) | position error 1 s (m) | 2 s (m) | peak accel ours (m/s^2) "
             "| reference (m/s^2) | peak diff | targets |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        rel = r["peak_accel_ours_mps2"] / r["peak_accel_reference_mps2"] - 1
        r["peak_rel_diff"] = rel
        r["targets_met"] = bool(r["error_2s_m"] <= TARGET_ERROR_M and abs(rel) <= TARGET_PEAK_REL)
        lines.append(
            f"| {r['manoeuvre']} | {r['speed_mps']:.0f} | {r['error_1s_m']:.3f} | {r['error_2s_m']:.3f} "
            f"| {r['peak_accel_ours_mps2']:.2f} | {r['peak_accel_reference_mps2']:.2f} | {100 * rel:+.1f}% "
            f"| {'met' if r['targets_met'] else 'MISSED'} |"
        )
    print("\n".join(lines))
    write_text_atomic(args.out, json.dumps(rows, indent=2))
    print(f"written {args.out}")
    if args.page:
        met = sum(r["targets_met"] for r in rows)
        body = "\n".join([
            "Our single-track model at 20 Hz against CommonRoad's `vehicle_dynamics_std` (BMW 320i, RK4 at 1 ms), "
            "the same inputs, with the reference car's tyre constants; CoG position error after 1 and 2 s and peak "
            "combined acceleration (second differences of each model's 20 Hz positions). Targets: position error "
            f"<= {TARGET_ERROR_M} m after 2 s, peak within {100 * TARGET_PEAK_REL:.0f}%.",
            "",
            *lines,
            "",
            f"Targets met in {met} of {len(rows)} rows.",
        ])  # fmt: skip
        page = write_results_page(args.page, "Vehicle dynamics against CommonRoad's reference model", body, command=module_command("benchmarks.vehicle_dynamics", argv),
                                  episodes=f"{len(rows)} manoeuvres x speeds, 2 s each", folder=args.results_dir)  # fmt: skip
        print(f"results page: {page}")


if __name__ == "__main__":
    main()
