# Baseline: the CAV driven by highway-env's IDM/MOBIL through the same discrete actions.
name: idm
kind: idm
