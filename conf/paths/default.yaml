# Every location; override paths.data_dir and paths.output_dir to move all reads and writes.
data_dir: ${repo:}/data
output_dir: ${repo:}/outputs
run_dir: ${hydra_output_dir:}   # this run's Hydra output folder
warmup_buffer: ${paths.data_dir}/warmup.parquet
experience_dir: ${paths.data_dir}/experience
models_dir: ${paths.output_dir}/models
experience_file: ${paths.experience_dir}/${planner.name}-${predictor.kind}-${scenario.family}-v${speed}-n${n}-h${h}-seed${seed}.parquet
