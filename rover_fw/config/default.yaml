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
  command_hold_s: 0.5                   # a command not renewed by send() for this long is replaced by zero throttle
  vesc_pole_pairs: 7                    # VESC only: motor pole pairs, ERPM = motor rpm x pole pairs
  bus_retry_min_s: 0.05                 # first wait before reopening a failed CAN bus (doubles per failure)
  bus_retry_max_s: 2.0                  # longest wait between reopen attempts

fc:
  attitude_rate_hz: 50                  # ATTITUDE rate requested with SET_MESSAGE_INTERVAL
  imu_rate_hz: 50                       # rate requested for imu_message
  link_timeout_s: 1.5                   # no HEARTBEAT for this long -> link lost
  system_id: 1                          # MAVLink system id of the flight controller we talk to
  component_id: 191                     # our own MAVLink component id (191 = onboard computer)
  imu_message: RAW_IMU                  # IMU message requested: RAW_IMU, SCALED_IMU (ArduPilot) or HIGHRES_IMU (PX4)
  heartbeat_rate_hz: 1.0                # rate of our own HEARTBEAT (as MAV_TYPE_ONBOARD_CONTROLLER)
  command_retries: 5                    # SET_MESSAGE_INTERVAL re-sent (1 s apart) until COMMAND_ACK, at most this often

camera:
  width: 640                            # requested capture size in pixels
  height: 480
  fps: 15                               # requested frame rate
  color_order: rgb                      # channel order the pipeline works in: rgb or bgr
  reopen_after_s: 2.0                   # no frame for this long -> close and reopen the camera
  reopen_after_failures: 5              # this many failed reads in a row (or end of a video file) -> reopen
  open_timeout_s: 10.0                  # longest wait for the first open at start-up before it is an error

lidar:
  mount_yaw_deg: 0.0                    # sensor forward axis relative to rover forward, CCW degrees
  min_range_m: 0.05                     # returns closer than this are the rover itself: ignored
  max_range_m: 12.0                     # returns farther than this are ignored
  restart_after_s: 2.0                  # no valid packet for this long -> reopen the port and restart the scan
  min_points_per_scan: 20               # a revolution with fewer points is dropped (resync debris)

odometry:
  wheel_rpm_std: 150.0                  # 1-sigma noise of one ESC's motor rpm (slip included) for the filter
  heading_std_rad: 0.02                 # 1-sigma noise of the FC heading
  yaw_rate_std_rad_s: 0.02              # 1-sigma noise of the FC yaw rate
  accel_std_mps2: 1.0                   # process noise: unmodelled body acceleration
  yaw_accel_std_rad_s2: 3.0             # process noise: unmodelled yaw acceleration
  max_dt_s: 0.5                         # a gap between samples longer than this is not extrapolated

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
  mode: auto                            # auto (sequential when a CPU encoder uses every core, else concurrent), concurrent (4 stages, newest result wins) or sequential
  perception: clip                      # clip, oracle (simulation only, always labelled) or auto
  grid_rows: 2                          # tile rows: near, far
  grid_cols: 3                          # tile columns: left, centre, right
  overlap: 0.2                          # shared area between neighbouring tiles, as a fraction
  encoder: auto                         # auto (fastest agreeing, measured here), onnx (ONNX Runtime), openvino or torch (open_clip)
  model: ViT-B-32                       # open_clip model name
  pretrained: laion2b_s34b_b79k         # open_clip pretrained tag (hub cache), ignored when weights is set
  weights: null                         # local checkpoint or ONNX directory for offline rovers
  precision: auto                       # auto, fp32, fp16 (CUDA), bf16 (OpenVINO, AMX/AVX512-BF16), int8 (ONNX dynamic) or int8-static (QDQ)
  device: auto                          # cpu, cuda or auto (CUDA when available)
  control_rate_hz: 50                   # rate of the command loop feeding the supervisor
  model_config_file: null               # open_clip model JSON (embed_dim, vision_cfg, text_cfg) for a custom architecture
  tile_resize: shortest                 # tile -> encoder input: shortest (open_clip: resize short side, centre crop) or squash
  encoder_threads: null                 # CPU threads of the encoder; null: library default (all cores), 1 leaves cores to other stages
  slicer_threads: 1                     # OpenCV threads (process-wide) of the slicer's resizes; null: OpenCV default (all cores)
  min_agreement: 0.999                  # auto takes a variant only if every probe tile's embedding has this cosine with torch fp32's
  auto_cache: "~/.cache/rover-fw/encoder-choice.json"  # auto's measured choice per model, CPU and runtimes; null: measure every start

prompts:
  navigability: "builtin:navigability"  # prompt database: builtin:NAME or a YAML path
  target: null                          # target prompt database YAML; null -> generated from target_text
  target_text: null                     # e.g. "a brown teddy bear"; the CLI --target overrides it
  cache_dir: "~/.cache/rover-fw/text-embeddings"  # text embeddings keyed by model, weights and prompt
  temperature: 100.0                    # tau of the positive/negative contrast score (CLIP's logit scale); large -> max wins

familiarity:
  # Places seen, as tile embeddings (no images); docs/perception.md has the formulas
  threshold: 0.85                       # cosine at or above which a tile matches a known place (and is merged into it)
  floor: 0.7                            # cosine at or below which a tile scores 0; the score ramps up to the threshold
  merge: count                          # count (running mean over s merged views) or rolling (lambda average)
  rolling_lambda: 0.2                   # weight of the new view in a rolling merge
  capacity: 512                         # places kept at most; the weakest is evicted to admit a new one
  half_life_s: 300.0                    # strength of a place halves after this long unseen; null: no decay
  min_strength: 0.05                    # places whose strength decayed below this are forgotten
  min_std: 4.0                          # tiles with pixel std (0..255) below this (blank walls) are not memorised
  settle_s: 3.0                         # a place scores only once it is this old: the frames just before are not "explored before"

supervisor:
  halt_distance_m: 0.35                 # LiDAR return closer than this along the motion -> halt
  corridor_margin_m: 0.05               # added to robot_radius_m for the swept corridor width
  command_timeout_s: 0.5                # no fresh decision for this long -> hold
  fc_timeout_s: 1.0                     # no attitude for this long -> hold
  esc_timeout_s: 0.5                    # any wheel without telemetry this long -> hold
  lidar_timeout_s: 0.5                  # no scan for this long -> hold (the kill-switch is blind)
  require_lidar: true                   # refuse to run without a LiDAR
  resume_clear_s: 0.5                   # a halt cause must be clear this long before motion resumes
  brake_decel_m_s2: 2.0                 # deceleration assumed for the braking distance added to the corridor
  lidar_min_valid_fraction: 0.05        # fewer valid returns than this fraction of beams -> blind -> hold
  spin_tolerance_m: 0.02                # a turn in place halts only for a return inside robot_radius_m less this

recorder:
  # One MCAP file per mission, in the report folder (channels and profiles: docs/recording.md)
  enabled: true                         # write a recording for every mission
  profile: foxglove                     # foxglove: JSON + Foxglove schemas; ros2: CDR + ROS 2 messages (ros2 bag)
  log_level: INFO                       # firmware log records at or above this go to the /log channel
  folder: recordings                    # where the .mcap files go (relative to the working directory)
  jpeg_quality: 80                      # camera frames are stored as JPEG at this quality (1..100)
  chunk_size_bytes: 65536               # a chunk is closed once it holds this many bytes
  flush_interval_s: 0.5                 # and at least this often, so a crash loses at most this much
  fsync: true                           # fsync after each flush so a power cut keeps the flushed data
  queue_size: 1024                      # messages waiting for the writer thread; beyond it they are dropped, counted
  max_pending_frames: 4                 # camera frames waiting at most; more are dropped first (they are big)

live_view:
  # The recorder's channels served live over the Foxglove WebSocket protocol (docs/recording.md)
  enabled: null                         # null: on in rover-fw sim, off in rover-fw run; true/false forces it
  host: 127.0.0.1                       # address to bind: 127.0.0.1 = this machine only; a LAN address to share
  port: 8765                            # TCP port (0 = any free port, logged at start)
  backlog: 256                          # messages queued per client; a slow client loses the oldest, never stalls the rover

mixer:
  # Motion mixer (docs/decision.md): column score D = sum_r w_r (nav - a_f fam - a_s lowstd), w_r ~ row_decay^r
  row_decay: 0.7                        # weight of each farther tile row relative to the one below it (0..1]
  familiarity_weight: 0.5               # a_f: how much a familiar (already seen) tile is avoided
  std_low: 12.0                         # tile pixel std (0..255) below which a tile counts as feature-poor
  std_penalty: 1.0                      # a_s: penalty of a tile with std 0, falling linearly to 0 at std_low
  temperature: 0.2                      # softmax temperature over columns: lower steers to the best column harder
  yaw_gain: 1.5                         # yaw rate (rad/s) per radian of steering bearing
  centering_gain: 0.25                  # sideways (omni) or yaw (differential) pull toward the freer side (0.5 slid the rover into posts beside the camera's view)
  speed_fraction: 0.5                   # cruise speed as a fraction of throttle_cap x max rim speed
  min_navigability: -0.6                # forward speed is zero at or below this navigability of the chosen way (oracle: an obstacle ~1.1 m ahead)
  ahead_min_navigability: null          # and at or below this near-row navigability straight ahead, where the body drives (-0.9: ~0.7 m on the oracle; null: off; docs/decision.md)
  stale_perception_s: 1.5               # no perception newer than this -> navigate and target lock stop

trap:
  window_s: 5.0                         # trapped when travelled less than min_distance_m within this window
  min_distance_m: 0.2
  halt_timeout_s: 2.0                   # or when the supervisor's proximity halt is asserted this long
  max_halts: 2                          # or when the supervisor halted this many times within window_s (0 = off)
  settle_s: 0.5                         # standstill in the trapped state before backing up / the look-around
  backup_distance_m: 0.3                # after a trap with supervisor halts, back away this far first (0 = off)
  backup_speed_m_s: 0.25                # speed of that back-up, opposite the last blocked translation
  backup_timeout_s: 4.0                 # the back-up ends after this long even if short of its distance

look_around:
  yaw_rate_rad_s: 0.8                   # turn rate of the 360 deg scan (CCW)
  bin_deg: 10.0                         # heading bin width; must divide 360
  sigma_deg: 20.0                       # Gaussian smoothing of the binned scores (circular)
  deviation_reward: 0.5                 # k: score bonus k*|heading - trap heading|/pi after a trap
  familiarity_weight: 0.5               # heading score = navigability - this x familiarity
  max_candidates: 4                     # candidate headings C0, C1, ... kept
  min_separation_deg: 30.0              # candidates closer than this to a better one are dropped
  timeout_s: 30.0                       # the turn ends (with what it saw) after this long
  heading_tolerance_deg: 8.0            # navigate turns to the chosen heading until within this
  heading_gain: 2.0                     # yaw rate (rad/s) per radian of heading error while turning to it

trail:
  # Where the rover drove (odometry); a look-around ranks headings back over it lower (docs/decision.md)
  spacing_m: 0.1                        # a trail point per this much travel
  radius_m: 0.5                         # a point of a heading's ray this close to the trail counts as driven
  step_m: 0.25                          # the ray is sampled every this far, from radius_m + step_m ...
  reach_m: 3.0                          # ... to this far from the rover
  weight: 0.8                           # a heading loses weight x (share of its ray over the trail) of its margin above a wall (0: off)
  block_ahead_m: 0.6                    # a kill-switch halt marks the spot this far along the blocked drive ...
  block_radius_m: 0.25                  # ... and a heading whose ray passes this close to a mark ...
  block_weight: 1.0                     # ... loses this share of its margin more (1: it scores as a wall)
  stall_marks: true                     # a trap by the distance rule while navigating marks the way ahead too

target_lock:
  detect_threshold: 0.2                 # a frame sees the target when any tile's target score reaches this
  detect_frames: 2                      # consecutive sighting frames before navigate/look-around lock on
  lost_threshold: 0.1                   # below this in every tile the frame has lost the target (<= detect)
  lost_timeout_s: 3.0                   # target lost this long -> back to navigate
  success_threshold: 0.6                # success: a near-row target score straight ahead at least this ...
  success_frames: 5                     # ... in this many consecutive frames ...
  success_range_m: 1.0                  # ... and the LiDAR range straight ahead at most this (null: vision alone)
  approach_speed_fraction: 0.3          # approach speed as a fraction of throttle_cap x max rim speed
  yaw_gain: 2.0                         # yaw rate (rad/s) per radian of target bearing
  search_yaw_rate_rad_s: 0.4            # turn toward the last bearing while the target is out of view
  target_gain: 2.0                      # approach column score D_c = target_gain x (target_c - lost_threshold)+ ...
  avoid_weight: 1.0                     # ... + avoid_weight x near-row navigability_c (0: straight at the target)
  steer_temperature: 0.2                # softmax temperature over D_c: the approach steers to the best column
  retry_after_trap_s: 10.0              # after a trap in target lock, no new lock for this long (0: lock again at once)
  arrive_speed_fraction: 0.3            # once the near-row target ahead reaches success_threshold, approach at this share of the speed
  ahead_min_navigability: null          # approaching anything but the target: no speed at or below this near-row navigability straight ahead (null: off)

blank_walls:
  column_std: null                      # a tile column whose every tile's pixel std is below this reads as a wall (null: off)

ablation:
  look_around: true                     # false: no look-around at all; start drives ahead, a trap fails the mission
  familiarity_fixed: null               # a value in [0, 1] replaces every familiarity score (familiarity off)

sim:                                    # the simulated world behind the sim devices (docs/sim.md)
  render_backend: auto                  # egl (PyBullet EGL plugin, Mesa), tiny (TinyRenderer) or auto (EGL, else tiny)
  mode: wire                            # wire (real drivers over CAN/MAVLink/serial, threads) or lockstep (in-process devices, one thread, repeatable)
  time_step_s: 0.01                     # simulated seconds per world step (motion and collision sub-steps)
  real_time_factor: 1.0                 # simulated seconds per wall second; 0 = as fast as the host allows
  seed: 0                               # seeds every random choice of the world and the oracle error model
  camera_rate_hz: 10.0                  # frames the sim camera renders per simulated second
  camera_forward_m: 0.2                 # lens ahead of the robot centre; keep it inside robot_radius_m
  lidar_height_m: 0.15                  # height of the simulated LiDAR's scan plane above the floor
  robot_height_m: 0.25                  # height of the robot's collision cylinder (radius geometry.robot_radius_m)
  wall_height_m: 2.0                    # occupied map cells are extruded this high
  wall_cell_m: 0.05                     # finer maps are merged to the largest cell size not above this
  wall_chunk_m: 0.5                     # TinyRenderer draws only the wall chunks (this size) a level view can see; 0 = every wall
  cull_min_wall_boxes: 2500             # ... on maps of at least this many wall boxes (cluttered ones: on open maps it costs more than it saves)
  render_worker: true                   # TinyRenderer draws in a forked copy of the world while the world steps (in process if it fails)
  camera_latency_s: 0.1                 # a frame reaches the firmware this long after it is taken (stamped then; the rover's CLIP pipeline decides 0.15-0.25 s after); the worker draws meanwhile
  unknown_cells: occupied               # unknown map cells become walls (occupied) or floor (free)
  near_clip_m: 0.01                     # camera near plane (a wall touching the robot stays in view)
  far_clip_m: 40.0                      # camera far plane; farther pixels have depth = this
  clock_stall_timeout_s: 2.0            # a sim clock sleep returns after this many wall seconds without progress
  max_contacts: 10000                   # collision contacts kept in world.contacts (the count goes on)
  oracle:                               # sim-only perception from segmentation and depth, always labelled oracle
    blocked_distance_m: 0.6             # nearest obstacle in a tile this close -> navigability -1
    open_distance_m: 3.0                # ... this far or farther -> +1 (linear in between)
    obstacle_percentile: 10.0           # percentile of the tile's obstacle depths taken as its nearest obstacle
    min_obstacle_fraction: 0.02         # tiles with fewer obstacle pixels than this fraction count as open
    target_min_fraction: 0.002          # a tile sees the target when this fraction of its pixels show it
    target_full_fraction: 0.1           # ... and scores +1 at this fraction
    target_max_distance_m: 8.0          # the target farther than this is not recognised
    textureless_std: 10.0               # tile pixel std below this counts as a texture-less view
    false_navigable_prob: 0.3           # error model: chance a texture-less wall tile is reported navigable
    missed_target_prob: 0.1             # error model: chance a frame misses a visible target
    score_noise_std: 0.05               # Gaussian noise added to every score (then clipped to [-1, 1])
    descriptor_dim: 512                 # length of the unit place descriptors given to the familiarity middleware
    descriptor_cell_m: 0.5              # descriptor = hashed histogram of (map cell of about this size, segment id) of the tile's pixels
    descriptor_stride_px: 1             # every this-th pixel (rows and columns) of the render goes into the descriptors and the truth
    truth_cell_m: 0.5                   # ground truth for the familiarity AUC: the map cells (about this size) a tile saw;
    truth_gap_s: 3.0                    # ... a tile looks at a seen place when a tile at least this much earlier (familiarity.settle_s)
    truth_min_cosine: 0.85              # ... saw nearly the same cells: histogram cosine at least this
    render_width: 160                   # the sim camera renders this small when the oracle perceives (its tile scores
    render_height: 120                  # ... are fractions: 640 x 480 gives the same within 0.01, docs/sim.md)
    render_backend: tiny                # renderer for oracle missions: TinyRenderer costs 38 ms a frame at 160 x 120 here, EGL (llvmpipe) 77 ms

gcs:
  # Ground-station link: the rover as a MAVLink 2 ground rover (MAVProxy, QGroundControl); docs/gcs.md
  endpoint: "udpout:127.0.0.1:14550"    # {udpin|udpout|tcp|tcpin}:HOST:PORT or serial:DEVICE:BAUD; null = no link
  system_id: 1                          # our MAVLink system id on this link
  component_id: 1                       # our component id (1 = autopilot, what ground stations target)
  heartbeat_rate_hz: 1.0                # HEARTBEAT rate (0.2..50)
  telemetry_rate_hz: 5.0                # SYS_STATUS, ATTITUDE, VFR_HUD, LOCAL_POSITION_NED, named values
  signing_key: null                     # 64 hex digits or a key file (hex or 32 bytes); set -> unsigned commands rejected
  link_id: 0                            # MAVLink 2 signing link id of our outgoing stream (0..255)
  manual_timeout_s: 0.5                 # MANUAL_CONTROL older than this drives as zero (deadman)
  manual_max_speed_m_s: 0.5             # full stick x or y: this speed (the throttle cap still applies)
  manual_max_yaw_rate_rad_s: 1.0        # full stick r: this yaw rate
  allowed_system_ids: [255]             # MAVLink system ids taken (others dropped, unauthorized_system); 255: MAVProxy, QGC, teleop
  allowed_peers: []                     # udpin/udpout: IP or IP:PORT datagrams are taken from ([] = any; others dropped unread)

deploy:
  # What rover-fw install sets up on the rover's computer (docs/deploying.md)
  user: rover-fw                        # unprivileged system user the service runs as (created by systemd-sysusers)
  extra_groups: []                      # groups beyond those the devices need (dialout, video), e.g. a GenTL producer's
  can_bitrate: 1000000                  # bit/s the install brings the socketcan ESC bus (devices.esc channel) up at
  can_restart_ms: 100                   # automatic restart after bus-off, ms (0 = stay off until the unit restarts)
  fc_usb: ["1209:5741", "2dae:*", "26ac:*"]  # VENDOR:PRODUCT[:SERIAL] of the FC's USB; udev names it /dev/rover-fc ([] = keep devices.fc)
  lidar_usb: ["10c4:ea60"]              # the LiDAR's USB-UART (LD06: CP2102); udev names it /dev/rover-lidar ([] = keep devices.lidar)
  watchdog_s: 3.0                       # systemd restarts the firmware when its control loop is silent this long
  recordings_budget_gb: 20.0            # mission folders beyond this total are deleted, oldest first, before each start
  min_free_gb: 2.0                      # rover-fw doctor warns when less disk than this is free for recordings
