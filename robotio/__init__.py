"""Robot data in and out: recordings to trials, and the live UR bridge (torch-free).

* ``robotio.rosbag``: ROS 1 / ROS 2 (SQLite3, MCAP) bags → trials (``tipforce import rosbag``).
* ``robotio.rtde``: UR RTDE CSV logs (ur_rtde's recorder) → trials (``tipforce import rtde``).
* ``robotio.mistool``: the published da Vinci instrument recordings (``tipforce import mis-tool``).
* ``robotio.csv_import``: a user's CSV logs of any signal set, through a TOML mapping file
  (``tipforce import csv``).
* ``robotio.bridge``: a robot source (live RTDE, or a log in real time) streamed to the
  server's WebSocket at 300 Hz (``tipforce robot stream``).

Heavy modules (numpy, scipy, pandas, rosbags, ur_rtde) are imported by these modules, never
by ``robotio.cli`` at import time, so ``tipforce --help`` stays fast.
"""
