# One raw frame on the serial line to the radio gateway, as sent or received, for replay.

uint8 DIRECTION_RX=0      # gateway -> PC
uint8 DIRECTION_TX=1      # PC -> gateway

std_msgs/Header header    # stamp: wall/sim time at which the frame was read or written
uint8 direction           # one of DIRECTION_*
uint8[] data              # the frame's bytes, undecoded
bool valid                # whether the frame decoded (CRC and length)
