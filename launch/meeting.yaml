# The meeting of the thesis' experiment 3 (§6.3, Fig. 6.4; the experiment itself, the one to
# cite, is `cambio experiment 3`): attention in a group. A virtual meeting around a round
# table: the agent, the speaker, turns head and eyes to each participant in turn (alice on its
# left, bob across the table, carol on its right), and the participants turn toward it.
#   cambio launch meeting
#   cambio launch meeting scene:=PATH/my_meeting.yaml
#   cambio launch meeting head:=human policy:=human   # a person's head, moving as people do
#   cambio launch meeting mode:=social                # who speaks is looked at: cambio speak bob
#   cambio launch meeting mode:=social timeline:="[[0, bob], [4, carol], [8, agent]]" timeline_period_s:=12
#   cambio launch meeting agents:=true            # every participant an agent: cambio speak bob
#   cambio launch meeting agents:=true renderers:=2   # their eyes rendered by two processes
# With agents:=true each avatar is an agent of its own (launch/agent.yaml: its perception,
# decision and control under /NAME), all in mode social, and so is the main agent.
# Watch: cambio topic echo /gaze/state, cambio snapshot (the overview camera).
arguments:
  - {name: mode, default: meeting, description: "meeting (the agent looks at each participant in turn, experiment 3) or social (everyone looks at whoever speaks: cambio speak NAME)"}
  - {name: agent_name, default: agent, description: "the agent's name among the participants (cambio speak NAME)"}
  - {name: timeline, default: "[]", description: "who speaks when: [[seconds after start, name], ...] ('' names silence; cambio speak holds until the next entry)"}
  - {name: timeline_period_s, default: 0.0, description: "the timeline starts over this often (s; 0: once)"}
  - {name: scene, default: meeting, description: "the meeting's scene (a file, or a packaged scene's name)"}
  - {name: backend, default: sim, description: "motor backend: sim or dynamixel"}
  - {name: head, default: "", description: "head description file, or a packaged head's name: human, thesis ('' = the default head)"}
  - {name: policy, default: thesis, description: "eye–neck coordination policy: thesis, thesis_literal or human"}
  - {name: port, default: "", description: "Dynamixel serial port ('' = the configuration's)"}
  - {name: rate_hz, default: 30.0, description: "eye-camera render rate (Hz)"}
  - {name: max_rate_hz, default: 60.0, description: "upper bound on the eye renders that the head's or the body's moves trigger (Hz); between moves the eyes render at rate_hz"}
  - {name: control_rate_hz, default: 100.0, description: "control rate (Hz, 1–2000): how often the movement is sampled, not the movement"}
  - {name: viewer, default: true, description: "serve the live web viewer (true or false)"}
  - {name: viewer_host, default: 127.0.0.1, description: "the viewer's address (0.0.0.0: every interface)"}
  - {name: viewer_port, default: 8080, description: "the viewer's TCP port (0: a free one)"}
  - {name: recognize, default: "true", description: "recognize (or learn) each participant's face"}
  - {name: memory_file, default: "", description: "associative memory file (JSON) kept across runs ('' = none)"}
  - {name: agents, default: false, description: "every participant is an agent with its own perception, decision and control (mode social for all)"}
  - {name: renderers, default: 1, description: "with agents: how many processes render the agents' eyes (launch/eyes.yaml), each a share"}
  - {name: agents_control_rate_hz, default: 25.0, description: "with agents: each participant's control rate (Hz)"}

include:
  - file: default.yaml
    unless: $(arg agents)
    arguments:
      scene: $(arg scene)
      backend: $(arg backend)
      head: $(arg head)
      policy: $(arg policy)
      port: $(arg port)
      rate_hz: $(arg rate_hz)
      max_rate_hz: $(arg max_rate_hz)
      control_rate_hz: $(arg control_rate_hz)
      viewer: $(arg viewer)
      viewer_host: $(arg viewer_host)
      viewer_port: $(arg viewer_port)
      recognize: $(arg recognize)
      memory_file: $(arg memory_file)
      decision_mode: $(arg mode)
      agent_name: $(arg agent_name)
  - file: default.yaml
    if: $(arg agents)
    arguments:
      scene: $(arg scene)
      backend: $(arg backend)
      head: $(arg head)
      policy: $(arg policy)
      port: $(arg port)
      rate_hz: $(arg rate_hz)
      max_rate_hz: $(arg max_rate_hz)
      control_rate_hz: $(arg control_rate_hz)
      viewer: $(arg viewer)
      viewer_host: $(arg viewer_host)
      viewer_port: $(arg viewer_port)
      recognize: $(arg recognize)
      memory_file: $(arg memory_file)
      decision_mode: social
      agent_name: $(arg agent_name)
      agents: true
      decision_batch_s: 0.05
  - file: eyes.yaml
    if: $(arg agents)
    for_each: {index: $(range renderers)}
    host: workstation
    arguments: {count: $(arg renderers), rate_hz: $(arg rate_hz)}
  - file: agent.yaml
    if: $(arg agents)
    for_each: {name: $(avatars scene)}
    host: head
    arguments: {head: $(arg head), policy: $(arg policy),
                control_rate_hz: $(arg agents_control_rate_hz)}

nodes:
  - name: floor
    type: floor
    host: head                              # beside decision (not essential: not required)
    parameters:
      agent_name: $(arg agent_name)
      timeline: $(arg timeline)
      timeline_period_s: $(arg timeline_period_s)
    respawn: {delay_s: 1.0, max_retries: 3}
