# Robot parameters that make a live trial decide within ~20-40 s of sim time (for tests only):
# a short sampling interval and a low observation threshold.
tau_ms: 600.0
pause_ms: 300.0
window_s: 0.3
theta_o: 12
