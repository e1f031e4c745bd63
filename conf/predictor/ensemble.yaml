# An ensemble (PETS) of `members` networks of the `base` option, bootstrapped.
# An ensemble (PETS): `members` networks of the `base` option, each fitted on its own bootstrap of
# the training windows; `probabilistic: true` gives each a Gaussian head (mean and bounded
# log-variance, NLL loss). The network and the training keys are the base option's own
# (conf/predictor/<base>.yaml, read by the `predictor_option` resolver): `--cfg job --resolve`
# and the recorded config show what ran. Override them as usual (predictor.epochs=50).
kind: ensemble-${predictor.base}   # the pair's name: its folder, its registered MLflow model
base: linreg         # the members' network: linreg, fcn, lstm
members: 5
probabilistic: false
net: ${predictor_option:${predictor.base},net}
epochs: ${predictor_option:${predictor.base},epochs}
batch_size: ${predictor_option:${predictor.base},batch_size}
lr: ${predictor_option:${predictor.base},lr}
loss_steps: ${predictor_option:${predictor.base},loss_steps}
