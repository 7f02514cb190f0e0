# A small 1-D convolutional network on the raw windows of every acceleration channel
# (pipeline/learning/cnn.py, docs/training.md "A deep baseline"): torch, the CPU build of the
# [torch] extra (make train-cnn installs it). Normalised with meta/stats.json, early-stopped on
# the validation split, seeded; saved as a state dict plus its settings (no pickle).
cnn:
  scaler: none              # the network normalises its input with meta/stats.json
  regressor:
    _target_: pipeline.learning.cnn.WindowCNN
    channels: [acc_ms2, acc_bogie_ms2, acc_bogie_centre_ms2, acc_car_body_ms2]   # every acceleration channel
    widths: [16, 32, 32, 32, 32]   # channels of the conv blocks (stride 2 each)
    kernel: 5               # samples (10 ms at 500 Hz)
    epochs: 200             # at most; stopped early after `patience` epochs without a better validation MAE
    epoch_fraction: 0.25    # each epoch: a random quarter of the training windows
    crop_fraction: 0.75     # each batch: a random 75 % stretch of its windows (validation MAE 1.49 Hz against 1.73 uncropped)
    patience: 16            # the learning rate halves after every 8 epochs without improvement
    batch_size: 128
    learning_rate: 0.002
    weight_decay: 0.0001
    max_train_minutes: 5.5  # the fit stops before an epoch would end past this (make train-cnn: under 10 min in all)
    threads: 2
    random_state: ${seed}
