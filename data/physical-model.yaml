# Physical-robot model fitted by swarm-analysis fit-physical (docs/calibration.md)
fitted:
  pause_ms:
    value: 1005.0
    ci95:
    - 1005.0
    - 1005.0
    what: median Sense Time increment per sample (sensing standstill)
  tau_ms:
    value: 2041.3277202072545
    ci95:
    - 2030.1767161430475
    - 2046.6042320446456
    what: mean regular cycle (gaps within 2 frames of the median) minus pause_ms
  r_v_min:
    value: 0.8089145429036402
    ci95:
    - 0.7455278763206487
    - 0.9919429175849226
    what: uniform per-robot speed factor, lower bound (moments)
  r_v_max:
    value: 1.2836493585951214
    ci95:
    - 1.0021171325410179
    - 1.3969303416744296
    what: uniform per-robot speed factor, upper bound (moments)
  per_sample_cv:
    value: 0.17827179535570042
    ci95:
    - 0.17265459916459694
    - 0.18389470302114658
    what: sd of per-cycle speed / the robot median (not simulated)
  frame_s:
    value: 0.22390464638925173
    ci95:
    - 0.22390464638925173
    - 0.22390464638925173
    what: tracker frame period (run span / frames)
data:
  runs:
  - data/real-calibration/CAL_1.csv
  - data/real-calibration/CAL_2.csv
  cycles: 3598
  gap_s_quantiles:
    '5': 2.9
    '25': 2.91
    '50': 3.13
    '75': 3.15
    '95': 4.721
  moving_s_median: 2.019999999999982
  robot_speed_factors:
    run0-robot1: 0.9977
    run0-robot2: 1.1542
    run0-robot3: 1.2402
    run0-robot4: 0.9501
    run0-robot5: 0.9182
    run1-robot1: 0.9902
    run1-robot2: 1.1529
    run1-robot3: 1.241
    run1-robot4: 0.9386
    run1-robot5: 0.8798
  speed_mps_nominal: 0.05
authors_speed_factor:
  loc: 0.8
  shape: 3.1
  scale: 0.095
  lo: 0.9
  hi: 1.5
  mean: 1.0940059364899253
  sd: 0.153994507454955
ours_speed_factor:
  mean: 1.0462819507493808
  sd_between_robots: 0.137044136816582
robot:
  tau_ms: 1983.9
  pause_ms: 1005.0
  pause_in_tau: false
  ca_in_tau: true
world:
  body:
    r_v_min: 0.8089
    r_v_max: 1.2836
tracker:
  frame_s: 0.2239
bootstrap:
  resamples: 500
  seed: 0
tau_by_simulation:
  real_cycle_s: 3.0463277202072545
  rounds:
  - tau_ms: 2041.3
    sim_cycle_s: 3.1
  - tau_ms: 1987.6
    sim_cycle_s: 3.05
  tau_ms: 1983.9
