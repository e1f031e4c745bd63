"""The terminal value's honesty where the planner asks it: at the learned model's predicted end
state, not at the recorded one.

    python -m benchmarks.value_horizon --pair DIR --values NAME=DIR [NAME=DIR ...] --buffers DIR
                                       [--page NAME [--results-dir docs/results] [--command TEXT]] [OVERRIDE ...]

A planner adds V(s_H') to each candidate's cost, where s_H' is the pair's open-loop prediction of
the state H' = h + the cost's tail steps ahead. `train_value`'s honesty (`val_spearman_rho`) scores
V at recorded states. Here, on episodes no value learned from (the plan_eval buffers, `*.parquet`,
under `--buffers`, e.g. the default row's episodes of `benchmarks/value.sh`), at every decision t
of each episode with H' recorded steps after it and a window before it:

- `recorded`: V at the recorded state t + H';
- `predicted`: V at the pair's prediction of that state from the window ending at t, fed the
  commands the CAV recorded over those H' steps (the HDVs observed throughout the window are
  predicted; any other is absent from the predicted state);
- both against the realised remaining cost from t + H' (`pipeline.value.targets`, with the
  configured planner's step costs and the value's own crash cost and discount).

Per value: Spearman's rho of each against the realised cost, rho of predicted against recorded
V, and the mean error [m] of the CAV's predicted end position. Planner, scenario, window
and horizon come from the `plan_eval` config with the OVERRIDEs (e.g. `+experiment=hard`).
`--page NAME` publishes the table as docs/results/NAME.md.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.data.buffer import check_same_scenario, read_buffers
from pipeline.errors import UserError
from pipeline.predictors.artifact import load_pair
from pipeline.reporting.results import RESULTS_DIR, module_command, named_folders, page_name, write_results_page
from pipeline.sim.features import CONTROL_FEATURES
from pipeline.value.features import value_features
from pipeline.value.model import ValueModel, load_value
from pipeline.value.targets import episode_scene, episode_targets, road_edges_y
from pipeline.value.training import rank_correlation

STEERING = CONTROL_FEATURES.index("steering")


class ValueHorizonError(UserError):
    """An input that cannot be compared (named in the message)."""


@dataclass
class EndStates:
    """One row per decision: the features of the recorded and of the predicted end state, the
    realised remaining cost's two parts from the recorded one, and the predicted CAV end position's error [m]."""

    recorded: np.ndarray
    predicted: np.ndarray
    step_cost: np.ndarray
    crash: np.ndarray
    position_error_m: np.ndarray
    episodes: int


def episode_end_states(episode: pd.DataFrame, f_cav, f_hdv, objective, scenario, *, window: int, steps: int, gamma: float,
                       vehicles: int) -> tuple[np.ndarray, ...] | None:  # fmt: skip
    """One episode's decisions t = window - 1 .. T - 1 - steps (None if it has none): the recorded
    and predicted end-state features, the realised cost parts from the end state, the position error."""
    states, present, controls = episode_scene(episode)
    targets = episode_targets(episode, objective, scenario, gamma=gamma, vehicles=vehicles)  # rows: steps 0 .. T-1
    decisions = np.arange(window - 1, len(targets.episode) - steps)
    if not len(decisions):
        return None
    edges = road_edges_y(scenario)
    span = decisions[:, None] + np.arange(-window + 1, 1)  # (B, w) the window's steps
    # the buffer's commands of row k are those after the action at k; the model's past commands
    # are those applied after each window step but the last, its future ones those after t .. t+H'-1
    past = controls[span[:, :-1]]
    future = controls[decisions[:, None] + np.arange(steps)]
    cav = f_cav.rollout(states[span, 0], past, future)[:, -1]  # (B, 6)
    seen = present[span].all(axis=1)  # (B, M) HDVs observed throughout the window
    hdv_windows = np.transpose(states[span, 1:], (0, 2, 1, 3))  # (B, M, w, 6)
    b, m = seen.shape
    hdv = f_hdv.rollout(hdv_windows.reshape(b * m, window, -1), horizon=steps)[:, -1].reshape(b, m, -1) if m else np.zeros((b, 0, 6))
    end = np.concatenate([cav[:, None], hdv], axis=1)
    wheel = future[:, -1, STEERING]
    predicted = value_features(end, wheel, edges, vehicles, seen)
    rows = decisions + steps
    error = np.hypot(*(cav[:, :2] - states[rows, 0, :2]).T)
    return targets.features[rows], predicted, targets.step_cost[rows], targets.crash[rows], error


def end_states(frame: pd.DataFrame, f_cav, f_hdv, objective, scenario, *, window: int, steps: int, gamma: float, vehicles: int) -> EndStates:
    """Every episode's decisions (`episode_end_states`), for values of discount `gamma` that see `vehicles` HDVs."""
    parts = []
    for _, episode in frame.sort_values(["episode", "step", "vehicle_id"]).groupby("episode", sort=True):
        part = episode_end_states(episode, f_cav, f_hdv, objective, scenario, window=window, steps=steps, gamma=gamma, vehicles=vehicles)
        if part is not None:
            parts.append(part)
    if not parts:
        raise ValueHorizonError(f"no episode has the {window}-step window and {steps} steps after a decision that a comparison needs")
    joined = [np.concatenate(column) for column in zip(*parts)]
    return EndStates(*joined, episodes=len(parts))


def compare(value: ValueModel, ends: EndStates) -> dict:
    realised = ends.step_cost + value.crash_cost * ends.crash
    at_recorded, _ = value.predict(ends.recorded)
    at_predicted, _ = value.predict(ends.predicted)
    return {
        "decisions": len(realised),
        "episodes": ends.episodes,
        "rho_recorded": rank_correlation(at_recorded, realised),
        "rho_predicted": rank_correlation(at_predicted, realised),
        "rho_predicted_recorded": rank_correlation(at_predicted, at_recorded),
        "position_error_m": float(np.mean(ends.position_error_m)),
    }


def _number(x: float | None) -> str:
    return "undefined" if x is None else f"{x:.3f}"


def table(results: dict[str, dict], steps: int) -> list[str]:
    lines = [f"| value | decisions (episodes) | rho at the recorded end state | rho at the predicted end state | rho predicted vs recorded V "
             f"| CAV end position error [m], {steps} steps |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for name, r in results.items():
        lines.append(f"| {name} | {r['decisions']:,} ({r['episodes']}) | {_number(r['rho_recorded'])} | {_number(r['rho_predicted'])} "
                     f"| {_number(r['rho_predicted_recorded'])} | {r['position_error_m']:.2f} |")  # fmt: skip
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pair", type=Path, required=True, help="the predictor pair the planner used (a published folder)")
    parser.add_argument("--values", nargs="+", required=True, metavar="NAME=DIR", help="published values (train_value)")
    parser.add_argument("--buffers", type=Path, required=True, help="plan_eval experience (*.parquet, searched recursively) no value learned from")
    parser.add_argument("--page", type=page_name, help="publish as docs/results/PAGE.md")
    parser.add_argument("--results-dir", type=Path, default=RESULTS_DIR)
    parser.add_argument("--command", help="the command the page names (default: this one); for scripts that call it")
    parser.add_argument("overrides", nargs="*", help="plan_eval config overrides (planner, scenario, window, h)")
    args = parser.parse_args(argv)
    named = named_folders(parser, "--values", args.values)
    try:
        import pipeline.config
        from pipeline import components

        app = pipeline.config.compose_in_process("plan_eval", args.overrides)
        cost = app.planner.get("cost")
        if not isinstance(cost, dict):
            raise ValueHorizonError(f"planner: {app.planner['name']} has no `cost` node, whose terms define the value's step cost; use an MPC planner")
        objective = components.build(cost, "planner.cost")
        steps = app.h + objective.tail_steps  # where the planner reads the value: the plan and its tail
        values = {name: load_value(folder) for name, folder in named.items()}
        f_cav, f_hdv = load_pair(args.pair, window=app.window, kind=app.predictor.kind)
        files = sorted(args.buffers.rglob("*.parquet"))
        if not files:
            raise ValueHorizonError(f"{args.buffers}: no experience buffers (*.parquet)")
        check_same_scenario(files, app.scenario)
        frame = read_buffers(files, made_by="plan_eval")
        results, ends = {}, {}
        for name, value in values.items():  # the pair's rollouts once for all values that read the same features and discount
            key = (value.discount, value.vehicles)
            if key not in ends:
                ends[key] = end_states(frame, f_cav, f_hdv, objective, app.scenario, window=app.window, steps=steps, gamma=value.discount,
                                       vehicles=value.vehicles)  # fmt: skip
            results[name] = compare(value, ends[key])
    except UserError as e:  # ArtifactError, BufferFileError, ConfigError: named
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
    lines = table(results, steps)
    print("\n".join(lines))
    if args.page:
        body = "\n".join([
            f"Decisions of the plan_eval episodes under `{args.buffers.name}` ({len(files)} buffer{'s' if len(files) != 1 else ''}) with a {app.window}-step window before "
            f"them and {steps} recorded steps after them (h={app.h} planned + {steps - app.h} tail: where the planner reads the value). "
            f"The pair: `{args.pair.name}`. 'rho' is Spearman's rank correlation with the realised remaining cost from the recorded end "
            "state; the predicted end state is the pair's open-loop prediction from the decision under the CAV's recorded commands.",
            "", *lines,
        ])  # fmt: skip
        page = write_results_page(args.page, "The terminal value at the predicted end state", body,
                                  command=args.command or module_command("benchmarks.value_horizon", argv),
                                  episodes=f"{next(iter(results.values()))['episodes']} a value", folder=args.results_dir)  # fmt: skip
        print(f"results page: {page}")


if __name__ == "__main__":
    main()
