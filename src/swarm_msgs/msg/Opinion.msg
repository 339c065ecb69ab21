# One swarm broadcast: the binary message a robot sends after each own observation
# (PAPER.md, Algorithm 1). Sent on /swarm/broadcast with best-effort QoS: it may be lost.

# What `value` carries, by information-sharing strategy
uint8 KIND_OBSERVATION=0  # u- (none), and u+ before deciding: the sender's latest observation O
uint8 KIND_DECISION=1     # u+ (positive) after deciding: the sender's final decision d_f
uint8 KIND_SOFT=2         # u^s (soft): m ~ Bernoulli(delta (1 - p) + (1 - delta) O)

builtin_interfaces/Time stamp  # sim time at which the message was sent
uint16 sender_id               # robot id of the sender, 1-based
uint32 seq                     # per-sender sequence number, starts at 1, +1 per message
uint8 value                    # 0 = non-vibrating, 1 = vibrating
uint8 kind                     # one of KIND_*
