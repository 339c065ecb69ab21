# Fitted constants of the accelerometer sensor model (docs/sensor-model.md).
# Written by benchmarks/fit_accel_model.py --write-yaml; edit by re-running it.
model: accelerometer
fitted_by: benchmarks/fit_accel_model.py
data:
- CAL_1.csv
- CAL_2.csv
n_samples: 3608
free:
- vib_amp_mps2
- vib_sigma_log
- bg_amp_mps2
- bg_sigma_log
- pos_sigma_m
- edge_max_weight
loss: 0.004585
ks_all:
  vibrating: 0.0566
  still: 0.0163
params:
  vib_amp_mps2: 2.77214
  vib_sigma_log: 0.764331
  bg_amp_mps2: 0.936484
  bg_sigma_log: 0.426502
  pos_sigma_m: 0.016101
  noise_mps2: 0.05
  motor_hz: 200.0
  horizontal_ratio: 0.25
  contact_half_length_m: 0.0165
  contact_half_width_m: 0.0125
  gravity_mps2: 9.80665
  lsb_mps2: 0.00059855
  edge_max_weight: 0.12961
