# The robot roster: one entry per robot of the swarm, resolved by
# swarm_robot.roster.load_roster (ids 1-based; namespace robot_<id> unless given).
# marker_id: the ArUco marker the robot carries (the real runs in shared/data/real-calibration);
# radio_address: the nRF24 pipe address of the physical robot.
robots:
  - {id: 1, marker_id: 10, radio_address: 0xE7E7E7E701}
  - {id: 2, marker_id: 11, radio_address: 0xE7E7E7E702}
  - {id: 3, marker_id: 6, radio_address: 0xE7E7E7E703}
  - {id: 4, marker_id: 39, radio_address: 0xE7E7E7E704}
  - {id: 5, marker_id: 14, radio_address: 0xE7E7E7E705}
