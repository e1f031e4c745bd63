"""Pipeline stages: `python -m stages.<name> [hydra overrides]`, each a pure `run(cfg)`."""
