# A chunk of raw accelerometer samples from one robot's IMU (MPU6050, 350 Hz), in sensor axes.
# The robot node filters the magnitude itself (high-pass, RMS over its 500 ms window).

std_msgs/Header header   # stamp: time of the FIRST sample in this chunk
uint16 robot_id          # 1-based
uint32 seq               # per-robot chunk counter, +1 per chunk (gaps = lost chunks)
float32 sample_rate_hz   # sampling rate, Hz (350 on the real robot); sample k at stamp + k / rate
float32[] ax             # acceleration along x, m/s^2 (gravity included)
float32[] ay             # acceleration along y, m/s^2
float32[] az             # acceleration along z, m/s^2
