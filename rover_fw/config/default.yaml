# rover-fw configuration: every key with its default and meaning.
# A rover file only needs the keys it changes; the rest take these values.
# Check a file with:  rover-fw config check rover.yaml

devices:
  # Device strings: SCHEME:ARGS[?option=value&...]  (rover-fw config check lists the accepted forms)
  esc: "dronecan:socketcan:can0"        # ESC bus: dronecan|vesc : socketcan|virtual|udp_multicast : channel
  fc: "mavlink:/dev/ttyACM0:921600"     # flight controller: mavlink:DEVICE:BAUD or mavlink:udpin:HOST:PORT
  camera: "opencv:/dev/video0"          # opencv:{index|/dev/videoN|file|gst:PIPELINE} or genicam:PRODUCER.cti
  lidar: "lds2d:LD06:/dev/ttyUSB0"      # lds2d:MODEL:PORT[:BAUD]; null only with supervisor.require_lidar false
  clock: system                         # system (monotonic wall clock) or sim (simulated time)

esc:
  wheel_ids: [0, 1, 2, 3]               # ESC index (DroneCAN RawCommand slot / VESC CAN id) of FL, FR, RL, RR
  wheel_direction: [1, -1, 1, -1]       # +1/-1 per wheel so positive throttle drives the rover forward
  node_id: 100                          # our DroneCAN node id (1..127)
  command_rate_hz: 50                   # fixed rate at which the newest command is re-sent (5..500)
  telemetry_timeout_s: 0.5              # a wheel whose status is older than this counts as lost

fc:
  attitude_rate_hz: 50                  # ATTITUDE rate requested with SET_MESSAGE_INTERVAL
  imu_rate_hz: 50                       # RAW_IMU / SCALED_IMU rate requested
  link_timeout_s: 1.5                   # no HEARTBEAT for this long -> link lost
  system_id: 1                          # MAVLink system id of the flight controller we talk to
  component_id: 191                     # our own MAVLink component id (191 = onboard computer)

camera:
  width: 640                            # requested capture size in pixels
  height: 480
  fps: 15                               # requested frame rate
  color_order: rgb                      # channel order the pipeline works in: rgb or bgr
  reopen_after_s: 2.0                   # no frame for this long -> close and reopen the camera

lidar:
  mount_yaw_deg: 0.0                    # sensor forward axis relative to rover forward, CCW degrees
  min_range_m: 0.05                     # returns closer than this are the rover itself: ignored
  max_range_m: 12.0                     # returns farther than this are ignored

geometry:
  drive: omni_x                         # omni_x (four omni wheels at 45 deg, 3 DOF) or differential (2 DOF)
  wheel_radius_m: 0.05
  gear_ratio: 16.0                      # motor turns per wheel turn (16:1)
  track_m: 0.30                         # distance between left and right wheel contact points
  wheelbase_m: 0.30                     # distance between front and rear axles
  max_motor_rpm: 30000                  # motor rpm at throttle 1.0 (about 9.8 m/s at the wheel)
  robot_radius_m: 0.22                  # footprint radius used by the LiDAR corridor check
  camera_height_m: 0.30                 # lens height above the floor
  camera_hfov_deg: 90.0                 # horizontal field of view
  camera_pitch_deg: 0.0                 # positive tilts the camera down

limits:
  throttle_cap: 0.2                     # |throttle| never exceeds this fraction (20% = about 2 m/s)
  max_yaw_rate_rad_s: 1.5               # largest yaw rate the mixer asks for
  distance_limit_m: 100.0               # mission fails once the odometry distance exceeds this
  time_limit_s: 900.0                   # mission fails after this many seconds

pipeline:
  mode: concurrent                      # concurrent (4 stages, newest result wins) or sequential
  perception: clip                      # clip, oracle (simulation only, always labelled) or auto
  grid_rows: 2                          # tile rows: near, far
  grid_cols: 3                          # tile columns: left, centre, right
  overlap: 0.2                          # shared area between neighbouring tiles, as a fraction
  encoder: onnx                         # onnx (ONNX Runtime) or torch (open_clip)
  model: ViT-B-32                       # open_clip model name
  pretrained: laion2b_s34b_b79k         # open_clip pretrained tag (hub cache), ignored when weights is set
  weights: null                         # local checkpoint or ONNX directory for offline rovers
  precision: fp32                       # fp32, fp16 (CUDA) or int8 (ONNX dynamic quantisation)
  device: auto                          # cpu, cuda or auto (CUDA when available)
  control_rate_hz: 50                   # rate of the command loop feeding the supervisor

prompts:
  navigability: "builtin:navigability"  # prompt database: builtin:NAME or a YAML path
  target: null                          # target prompt database YAML; null -> generated from target_text
  target_text: null                     # e.g. "a brown teddy bear"; the CLI --target overrides it
  cache_dir: "~/.cache/rover-fw/text-embeddings"  # text embeddings keyed by model, weights and prompt

supervisor:
  halt_distance_m: 0.35                 # LiDAR return closer than this along the motion -> halt
  corridor_margin_m: 0.05               # added to robot_radius_m for the swept corridor width
  command_timeout_s: 0.5                # no fresh decision for this long -> hold
  fc_timeout_s: 1.0                     # no attitude for this long -> hold
  esc_timeout_s: 0.5                    # any wheel without telemetry this long -> hold
  lidar_timeout_s: 0.5                  # no scan for this long -> hold (the kill-switch is blind)
  require_lidar: true                   # refuse to run without a LiDAR
  resume_clear_s: 0.5                   # a halt cause must be clear this long before motion resumes
