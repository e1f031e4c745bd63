"""State predictors f_CAV(X, A) and f_HDV(X): networks, normalisation, training, artifacts."""

from pipeline.predictors.artifact import ArtifactError, load_pair, load_predictor, save_pair, save_predictor
from pipeline.predictors.predictor import Predictor

__all__ = ["ArtifactError", "Predictor", "load_pair", "load_predictor", "save_pair", "save_predictor"]
