# Servo trajectory export (cobra export-gait, cobra_cli/export/).
# The trajectory regenerated from a plan's CPG schedule must match the plan's recorded joints within
# this, rad (it is the same code, so the difference is float round-off; a larger one means the CPG
# settings differ from the planner's, and the export is refused).
match_tolerance_rad: 1.0e-5
# Accepted --rate range, Hz (the CPG itself runs at configs/cpg.yaml rate_hz = 200 Hz).
min_rate_hz: 1.0
max_rate_hz: 10000.0
# Longest trajectory accepted (a preset's --duration, a plan's joints.t or cpg.duration_s), s.
max_duration_s: 3600.0
# rosbag2 export (cobra export-gait --format rosbag): a folder that `ros2 bag info` / `ros2 bag play` read.
rosbag:
  storage: mcap                 # mcap or sqlite3 (--storage overrides)
  version: 8                    # rosbag2 metadata version: 8 (QoS profiles as text, as Humble and Iron write them) or 9 (Jazzy's)
  distro: humble                # whose message definitions are written: humble, iron, jazzy or kilted
  trajectory_topic: /joint_trajectory_controller/joint_trajectory   # the controller's command topic
  start_stamp_s: 0.0            # stamp of the plan's t = 0 (--start-stamp overrides)
  map_frame: map                # tf parent of the CoM frame, frame of the path, corridor, obstacles, goal
  com_frame: com                # the CoM frame (x along the body heading)
# ros2_control block of `cobra urdf`.
ros2_control:
  hardware_plugin: mock_components/GenericSystem   # replace with the robot's hardware interface
