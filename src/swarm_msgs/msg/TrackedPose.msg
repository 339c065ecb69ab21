# One robot's pose from the overhead tracker (an entry of TrackedPoses).

uint16 robot_id                  # robot number, 1-based
uint16 marker_id                 # ArUco id of its marker
float64 x                        # m, arena frame (origin at a tile corner, x along the columns)
float64 y                        # m, arena frame (y along the rows)
float64 yaw                      # rad, heading from +x towards +y, in [-pi, pi)
builtin_interfaces/Time stamp    # capture time of the frame this pose was measured in
float64 age_s                    # s, TrackedPoses.header.stamp - stamp (0 when measured now)
bool stale                       # true: not measured in this frame (the last measured pose)
int16 column                     # tile column under (x, y) (clipped to the grid)
int16 row                        # tile row under (x, y) (row 0 at the largest y; clipped)
bool on_arena                    # false when (x, y) lies off the tiles
