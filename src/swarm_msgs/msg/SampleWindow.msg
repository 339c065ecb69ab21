# One sample window of a robot's IMU, made by the sim's sensor model at the robot's pose in
# answer to a SampleRequest: raw samples that the robot's own detector turns into the energy E
# (high-pass, RMS), or, for a model that draws E itself (gamma), that energy.

std_msgs/Header header   # stamp: sim time at which the window was made; frame robot_<i>/imu
uint16 robot_id          # 1-based
uint32 seq               # the SampleRequest's seq
float32 sample_rate_hz   # sampling rate, Hz (350); sample k at k / rate into the window
float32[] ax             # acceleration along x, m/s^2 (gravity included); empty with energy
float32[] ay             # acceleration along y, m/s^2
float32[] az             # acceleration along z, m/s^2
float64 energy           # the window's energy E, m/s^2 RMS, when the model draws it; NaN: from the samples
