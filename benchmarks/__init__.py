"""Benchmarks: micro-benchmarks run as `python -m benchmarks.<name>`; comparisons of planners,
predictors and scenarios as `bash benchmarks/<name>.sh` (Hydra multiruns, one table each)."""
