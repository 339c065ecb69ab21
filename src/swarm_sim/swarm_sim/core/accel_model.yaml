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
loss: 0.005275
ks_all:
  vibrating: 0.0666
  still: 0.0148
params:
  vib_amp_mps2: 2.90083
  vib_sigma_log: 0.765226
  bg_amp_mps2: 0.940027
  bg_sigma_log: 0.433749
  pos_sigma_m: 0.0176856
  noise_mps2: 0.05
  motor_hz: 200.0
  horizontal_ratio: 0.25
  contact_half_length_m: 0.0165
  contact_half_width_m: 0.0125
  gravity_mps2: 9.80665
  lsb_mps2: 0.00059855
