# swarm_tracker: the arena the overhead camera looks at, and how to track in it.
# Read by swarm_tracker.core.config.load_config (the dataclass defaults equal this file; a test
# checks it). Units: metres, degrees where the key says _deg, pixels where it says _px.
# Arena frame: origin at one corner of the tiles, x along the columns, y along the rows, z up.
# Tile of a point: column = floor(x / 0.2), row = 4 - floor(y / 0.2) (world.txt convention).
# A marker's yaw is the direction its top edge faces (OpenCV corners 0 -> 1), from +x to +y.

dictionary: DICT_4X4_50          # cv2.aruco predefined dictionary

arena:
  size_m: 1.0                    # 5 x 5 tiles of 0.2 m
  tiles_per_side: 5

corner_markers:                  # fixed on the floor, anchor the image -> arena homography
  size_m: 0.05                   # black square edge (without the white margin)
  min_visible: 3                 # corner markers needed for a (re)fit
  markers:                       # centres 1 cm outside the tile corners
    - {id: 0, x: -0.035, y: -0.035, yaw_deg: 90.0}
    - {id: 1, x: 1.035, y: -0.035, yaw_deg: 90.0}
    - {id: 2, x: 1.035, y: 1.035, yaw_deg: 90.0}
    - {id: 3, x: -0.035, y: 1.035, yaw_deg: 90.0}

robot_markers:
  size_m: 0.025                  # black square edge
  height_m: 0.035                # marker above the floor (robot height); parallax-corrected
                                 # when the camera matrix is known
  yaw_offset_deg: 0.0            # robot heading = marker yaw + this
  ids:                           # robot number -> marker id (real data: CAL_1.csv)
    1: 10
    2: 11
    3: 6
    4: 39
    5: 14

camera:
  focal_px: null                 # without a calibration file: focal length (px) at the frame
                                 # size, principal point at the centre; null = unknown

detection:
  corner_refinement: contour     # none | subpix | contour
  adaptive_win_min: 7            # adaptive-threshold window(s), px (one window: min == max)
  adaptive_win_max: 7
  adaptive_win_step: 10
  adaptive_constant: 7.0
  min_marker_perimeter_px: 40.0
  linear_gamma: 2.2              # camera tone curve undone before detection (1.0 = off)
  roster_dictionary: true        # decode against the configured ids only (more bits corrected)
  error_correction_rate: 1.0     # corrects int(maxCorrectionBits * rate) bits
  pixels_per_cell: 8             # bit-cell resampling when reading a marker
  cell_margin: 0.3               # share of each cell's edge ignored when reading it
  roi_tracking: true             # between full-frame searches, search around known robots only
  full_search_period_s: 1.0      # a full-frame search at least this often, s
  untracked_search_period_s: 0.2 # ... and this often while a configured robot has no track
  roi_margin_px: 12
  second_pass: true              # missed robots: their window again, upscaled, more thresholds
  second_pass_upscale: 3
  second_pass_win_min: 5         # px of the upscaled window
  second_pass_win_max: 35

tracking:
  max_speed_mps: 0.3             # faster apparent motion is a rejected jump (robots: ~0.05 m/s)
  jump_tolerance_m: 0.01         # measurement slack added to the speed bound
  max_age_s: 1.0                 # poses older than this are not reported
  reacquire_frames: 5            # consistent rejected frames that move a track
  confirm_frames: 2              # consistent reads before a new track is reported
