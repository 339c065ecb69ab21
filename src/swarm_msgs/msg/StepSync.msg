# Lock-step: the sim's start of a step, after the step's clock, ToF and windows were sent.
# A robot takes the step once it holds everything the batch engine's twin would: the ToF of
# `stamp`, the window it waits for, and every opinion listed here.

builtin_interfaces/Time stamp  # sim time of the step
uint32[] opinions_sent         # per robot id 1..n (index id - 1): opinions broadcast before this step
