# A robot asks the simulated IMU for the sample window of the pause it starts now
# (docs/live-trial.md, "Sensing"): the sim answers on /robot_<i>/sample with a SampleWindow.

builtin_interfaces/Time stamp  # sim time at which the pause starts
uint16 robot_id                # 1-based
uint32 seq                     # per-robot window counter, starts at 1, +1 per request
