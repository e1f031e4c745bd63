"""The predictor pair as an MLflow Model (pyfunc flavour), so it can be registered, versioned,
aliased and loaded with `mlflow.pyfunc.load_model("models:/crash-avoidance-linreg@champion")`.

The model's one artifact is the published pair folder (cav.pt, hdv.pt, manifest.json), checked
by `load_pair` on load exactly like a local folder. `predict` takes one row per vehicle window:

| column | meaning |
|---|---|
| agent | `cav` or `hdv` |
| `<feature>_t<k>` for k = 0..window-1 | the window's states, oldest first: x, y, vx, vy, ax, ay, and for the CAV also throttle, steering, brake (0 for HDVs) |

and returns the predicted next state (x, y, vx, vy, ax, ay) of each row. Loading needs this
package importable (the project installed), as for any model whose code is not vendored.
"""

from __future__ import annotations

import logging

import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.predictors.artifact import manifest_window
from pipeline.sim import CONTROL_FEATURES, STATE_FEATURES

MODEL_ARTIFACT = "mlflow_model"  # the run's artifact path of the MLflow Model
PAIR_KEY = "pair"


def registered_name(kind: str) -> str:
    return f"crash-avoidance-{kind}"


def input_columns(window: int) -> list[str]:
    feats = list(STATE_FEATURES) + list(CONTROL_FEATURES)
    return ["agent"] + [f"{f}_t{k}" for k in range(window) for f in feats]


def _python_model_class():
    import mlflow.pyfunc

    class PredictorPairModel(mlflow.pyfunc.PythonModel):
        def load_context(self, context) -> None:
            from pipeline.predictors.artifact import load_pair

            self.folder = Path(context.artifacts[PAIR_KEY])
            self.window = manifest_window(self.folder)
            self.cav, self.hdv = load_pair(self.folder, window=self.window)

        def predict(self, context, model_input: pd.DataFrame, params=None) -> pd.DataFrame:
            feats = list(STATE_FEATURES) + list(CONTROL_FEATURES)
            out = np.zeros((len(model_input), len(STATE_FEATURES)))
            values = model_input[input_columns(self.window)[1:]].to_numpy(dtype=np.float64)
            values = values.reshape(len(model_input), self.window, len(feats))
            for agent, pred in (("cav", self.cav), ("hdv", self.hdv)):
                rows = (model_input["agent"] == agent).to_numpy()
                if rows.any():
                    states = values[rows, :, : len(STATE_FEATURES)]
                    controls = values[rows, :, len(STATE_FEATURES) :] if agent == "cav" else None
                    out[rows] = pred.predict(states, controls)
            return pd.DataFrame(out, columns=list(STATE_FEATURES))

    return PredictorPairModel


def example_input(window: int) -> pd.DataFrame:
    """A CAV and an HDV window at 20 m/s, for the signature and the input example."""
    rows = []
    for agent in ("cav", "hdv"):
        row = {"agent": agent}
        for k in range(window):
            state = {"x": 20.0 * 0.05 * k, "y": 4.0, "vx": 20.0, "vy": 0.0, "ax": 0.0, "ay": 0.0}
            controls = {"throttle": 0.0, "steering": 0.0, "brake": 0.0}
            row.update({f"{f}_t{k}": v for f, v in {**state, **controls}.items()})
        rows.append(row)
    return pd.DataFrame(rows, columns=input_columns(window))


def log_pair_model(tracker, folder: Path, kind: str) -> str | None:
    """Log the pair as an MLflow Model of the tracker's run and register it as
    `crash-avoidance-<kind>` (a new version). Returns the version, None when not tracked."""
    if not (tracker.enabled and tracker.run_id) or tracker.lost:
        return None
    import mlflow.pyfunc
    from mlflow.models import infer_signature

    window = manifest_window(folder)
    example = example_input(window)
    model_cls = _python_model_class()
    with tempfile.TemporaryDirectory() as tmp:
        local = Path(tmp) / "model"
        model = model_cls()
        model.load_context(type("Ctx", (), {"artifacts": {PAIR_KEY: str(folder)}})())
        signature = infer_signature(example, model.predict(None, example))
        pyfunc_log = logging.getLogger("mlflow.pyfunc")
        level = pyfunc_log.level
        pyfunc_log.setLevel(logging.ERROR)  # not its CloudPickle note: docs/stages.md says what loading a pyfunc means
        try:
            mlflow.pyfunc.save_model(
                str(local),
                python_model=model_cls(),
                artifacts={PAIR_KEY: str(folder)},
                signature=signature,
                input_example=example,
                pip_requirements=["torch", "pandas", "numpy"],  # explicit: no slow inference run
            )
        finally:
            pyfunc_log.setLevel(level)
        tracker.log_artifacts(local, MODEL_ARTIFACT)
    return tracker.register(registered_name(kind), MODEL_ARTIFACT)
