# The whole graph: the simulated head in its default scene, headless.
#   cambio launch default                         # sim motors, the head scans the scene's objects
#   cambio launch default decision_mode:=idle     # then: cambio look --object red_ball
#   cambio launch default memory_file:=memory.json   # learned objects kept across runs
#   cambio launch default backend:=dynamixel port:=/dev/ttyUSB0
# Split over two machines (docs/security.md): `--host workstation` starts the renderer and
# perception, `--host head` control (and its servos) and decision.
#   cambio launch default record:=run.mcap        # the whole run recorded (docs/recording.md)
#   cambio launch default viewer:=false           # without the web page (http://127.0.0.1:8080/)
#   cambio launch default body_start:="[0.5, -1.0, 45]"   # the body elsewhere (then: cambio walk)
#   cambio launch default idle_gaze:=true blinks:=true    # alive when idle (docs/control.md)
arguments:
  - {name: backend, default: sim, description: "motor backend: sim or dynamixel"}
  - {name: scene, default: "", description: "scene file, or a packaged scene's name ('' = the default scene)"}
  - {name: head, default: "", description: "head description file, or a packaged head's name: human, thesis ('' = the default head)"}
  - {name: policy, default: thesis, description: "eye–neck coordination policy: thesis, thesis_literal or human"}
  - {name: vergence_source, default: auto, description: "target depth from the Z-buffer (zbuffer), stereo disparity (disparity), or auto: disparity with real cameras, else the Z-buffer"}
  - {name: port, default: "", description: "Dynamixel serial port ('' = the configuration's)"}
  - {name: dynamixel_config, default: "", description: "Dynamixel configuration ('' = packaged)"}
  - {name: decision_mode, default: scan, description: "idle, scan (each scene object in turn), sequence, meeting (each avatar in turn), social (who speaks is looked at: launch meeting), tour (walk through the scene looking at each object), saliency (the most salient point not yet seen) or search (for label)"}
  - {name: label, default: "", description: "what decision_mode search looks for (a learned label)"}
  - {name: sequence, default: "[]", description: "object names to look at in turn, for decision_mode sequence (a YAML list)"}
  - {name: recognize, default: "true", description: "recognize (or learn) what each fixation shows"}
  - {name: memory_file, default: "", description: "associative memory file (JSON) kept across runs ('' = none)"}
  - {name: agent_name, default: agent, description: "the agent's name among a meeting's participants (decision_mode social, cambio speak)"}
  - {name: dwell_s, default: 1.5, description: "seconds the decision node keeps looking after a fixation"}
  - {name: rate_hz, default: 30.0, description: "eye-camera render rate (Hz)"}
  - {name: max_rate_hz, default: 60.0, description: "upper bound on the eye renders that the head's or the body's moves trigger (Hz); between moves the eyes render at rate_hz"}
  - {name: control_rate_hz, default: 100.0, description: "control rate (Hz, 1–2000): how often the movement is sampled, not the movement"}
  - {name: record, default: "", description: "MCAP file to record the run into ('' = no recording)"}
  - {name: record_profile, default: lossless, description: "the recording's profile: lossless (compact, bit-identical on replay), full (every frame as sent, large) or small (images and depth rounded, lossy)"}
  - {name: cameras, default: "", description: "stereo calibration file of real eye cameras (docs/cameras.md): the camera node then publishes the eye images ('' = rendered eyes)"}
  - {name: left_camera, default: "0", description: "left camera source, with cameras: V4L2 index or /dev/videoN, video file, image folder or OpenCV URL"}
  - {name: right_camera, default: "1", description: "right camera source, with cameras"}
  - {name: camera_latency_s, default: 0.0, description: "a frame's exposure-to-arrival delay (s), with cameras"}
  - {name: body_start, default: "[0.0, 0.0, 0.0]", description: "the body's start pose [x, y, yaw_deg] (m, degrees)"}
  - {name: idle_gaze, default: false, description: "small saccades away from a fixated point and back (true or false)"}
  - {name: blinks, default: false, description: "spontaneous and gaze-evoked blinks, drawn on the agent's avatar (true or false)"}
  - {name: decision_batch_s, default: 0.0, description: "the decision node handles what arrived at most this often (s; 0: at once): a group's main agent takes one tick of its 20 Hz"}
  - {name: agents, default: false, description: "every avatar of the scene is an agent of its own (launch meeting agents:=true includes their nodes)"}
  - {name: viewer, default: true, description: "serve the live web viewer (true or false)"}
  - {name: viewer_host, default: 127.0.0.1, description: "the viewer's address (0.0.0.0: every interface)"}
  - {name: viewer_port, default: 8080, description: "the viewer's TCP port (0: a free one)"}

include:
  - file: environment.yaml
    host: workstation
    arguments: {scene: $(arg scene), head: $(arg head), rate_hz: $(arg rate_hz),
                max_rate_hz: $(arg max_rate_hz), real_cameras: $(arg cameras), agents: $(arg agents),
                agent_name: $(arg agent_name)}
  - file: camera.yaml
    host: head
    if_set: $(arg cameras)
    arguments: {calibration: $(arg cameras), left: $(arg left_camera),
                right: $(arg right_camera), head: $(arg head), latency_s: $(arg camera_latency_s)}
  - file: perception.yaml
    host: workstation
    unless: $(arg agents)
    arguments: {vergence_source: $(arg vergence_source)}
  - file: perception.yaml  # an agent of a group sees the others through its own eyes
    host: workstation
    if: $(arg agents)
    arguments: {vergence_source: $(arg vergence_source), object_cameras: [left, right]}
  - file: control.yaml
    host: head
    arguments:
      backend: $(arg backend)
      head: $(arg head)
      policy: $(arg policy)
      port: $(arg port)
      dynamixel_config: $(arg dynamixel_config)
      rate_hz: $(arg control_rate_hz)
      idle_gaze: $(arg idle_gaze)
      blinks: $(arg blinks)
  - file: navigation.yaml
    host: head
    arguments: {body_start: $(arg body_start)}
  - file: viewer.yaml
    host: workstation
    if: $(arg viewer)
    arguments: {host: $(arg viewer_host), port: $(arg viewer_port)}

nodes:
  - name: decision
    type: decision
    host: head
    batch_s: $(arg decision_batch_s)
    parameters:
      mode: $(arg decision_mode)
      sequence: $(arg sequence)
      label: $(arg label)
      recognize: $(arg recognize)
      memory_file: $(arg memory_file)
      dwell_s: $(arg dwell_s)
      head: $(arg head)
      agent_name: $(arg agent_name)
      agents: $(arg agents)
    respawn: {delay_s: 1.0, max_retries: 3}

  - name: recorder
    type: recorder
    host: workstation
    if_set: $(arg record)
    parameters:
      output: $(arg record)
      profile: $(arg record_profile)
      head: $(arg head)
