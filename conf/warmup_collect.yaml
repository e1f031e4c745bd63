# warmup_collect: random-action episodes (Algorithm 1, #1).
defaults:
  - config
  - _self_

stage: warmup_collect
episodes: 50    # the authors' 50 warm-up episodes
