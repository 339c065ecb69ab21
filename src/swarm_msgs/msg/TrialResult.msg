# The outcome of one trial, published once by trial_monitor on /trial/result (latched).

std_msgs/Header header     # stamp: sim time at which the trial ended
string trial_id            # free-form id (e.g. the output folder name)
string strategy            # none | positive | soft
float64 eta                # soft-feedback eta (unused unless strategy = soft)
float64 fill               # true fill ratio f* of the arena pattern
uint32 seed                # trial seed
float64 t_end              # s, the trial's time limit
string end_reason          # all_decided | t_end | robots_lost
float64 decision_time      # s: when the last robot made its final decision (t_end if any never did)
float64 accuracy           # mean over robots of belief in the correct answer at decision time
bool all_decided           # every robot reached a decision before t_end
uint16[] robot_ids         # per robot (same order in every array below)
int8[] decisions           # final decision, RobotState.DECISION_*
float64[] decision_times   # s, NaN if undecided
float64[] beliefs          # p at decision time (at the end if undecided)
uint16[] lost_robots       # ids of robots whose state stopped arriving before the end
string parameters_yaml     # the full parameter set of the trial, as YAML
