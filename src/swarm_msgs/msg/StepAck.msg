# Lock-step: a robot's answer to the step at `stamp` (docs/live-trial.md, "Lock-step").

builtin_interfaces/Time stamp  # sim time of the step this robot took
uint16 robot_id                # 1-based
float64 v                      # the command it holds until its next step: linear, m/s
float64 omega                  # angular, rad/s
uint32 opinions_sent           # opinions broadcast so far (the highest Opinion.seq)
uint32 windows_requested       # sample windows asked for so far (the highest SampleRequest.seq)
