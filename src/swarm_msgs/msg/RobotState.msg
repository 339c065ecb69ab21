# The state of one robot's Bayesian decision process and its message counters,
# published on /robot_<id>/state after every change (and at a low rate otherwise).

int8 DECISION_NONE=-1            # no decision yet (d_f = -1)
int8 DECISION_NON_VIBRATING=0    # decided f < 0.5 (p > p_c)
int8 DECISION_VIBRATING=1        # decided f > 0.5 ((1 - p) > p_c)

std_msgs/Header header           # stamp: sim time of this state
uint16 robot_id                  # 1-based
float64 alpha                    # Beta posterior alpha (prior + own + received ones)
float64 beta                     # Beta posterior beta (prior + own + received zeros)
float64 belief                   # p = P(f < 0.5) = I_0.5(alpha, beta), in [0, 1]
int8 decision                    # one of DECISION_*
float64 decision_time            # s (sim time) of the latest decision change; NaN if none
float64 belief_at_decision       # p when the current decision was made; NaN if none
uint32 decision_changes          # how many times the decision changed (0 or 1 unless soft)
uint32 own_observations          # O_count: own observations taken
uint32 own_positive              # own observations with O = 1
uint32 msgs_sent                 # opinions broadcast
uint32 msgs_received             # opinions received and integrated
uint32 msgs_dropped              # opinions lost on receipt (radio drop model, full queue)
uint32 msgs_duplicate            # opinions rejected as already seen (per-sender seq)
uint32 malformed_inputs          # messages on any input topic that were rejected and logged
string[] rejected_reasons        # why, by reason (swarm_robot.core.guard; docs/reliability.md)
uint32[] rejected_counts         # how many for each of rejected_reasons (they sum to the above)
uint32 samples_missed            # sample windows skipped: too few accelerometer samples arrived
uint32 accel_chunks_lost         # accelerometer chunks missing (gaps in AccelChunk.seq)
float64 last_energy              # E of the latest own vibration sample (RMS); NaN if none
