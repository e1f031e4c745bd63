# Every location; override paths.data_dir and paths.output_dir to move all reads and writes.
defaults:
  - paths_schema
  - _self_

data_dir: ${repo:}/data
output_dir: ${repo:}/outputs
run_dir: ${hydra:runtime.output_dir}
warmup_buffer: ${paths.data_dir}/warmup.parquet
experience_dir: ${paths.data_dir}/experience
models_dir: ${paths.output_dir}/models
experience_file: ${paths.experience_dir}/${planner.name}-${predictor.kind}-${scenario.family}-v${speed}-n${n}-h${h}-seed${seed}.parquet
