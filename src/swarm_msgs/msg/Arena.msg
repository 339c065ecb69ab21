# The arena of a trial: published once, latched (TRANSIENT_LOCAL, depth 1), on /arena.

std_msgs/Header header
float64 size_m            # side length of the square arena, m (1.0)
uint8 tiles_per_side      # tiles per side (5)
uint8[] vibrating         # row-major tile map, index row * tiles_per_side + col; 1 = vibrating
                          # row counts from the edge with the largest y:
                          # (x, y) lies on (col, row) = (floor(x / tile), tiles - 1 - floor(y / tile))
float64 fill              # fraction of vibrating tiles, f*
uint32 seed               # seed the pattern was drawn from (0 if read from a file)
