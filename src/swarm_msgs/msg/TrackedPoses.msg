# The overhead tracker's robots after one frame, published on /tracker/tracks.
# header.stamp: capture time of that frame (video: its time in the file; device: when it was
# grabbed; image topic: the image's stamp). header.frame_id: the arena frame.
# One entry per confirmed robot track in ascending robot number; a robot not measured in this
# frame is stale (stale = true, its own stamp and age) or left out (camera_node stale_poses).

std_msgs/Header header
TrackedPose[] poses
