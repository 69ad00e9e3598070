# One agent of a group (`cambio launch meeting agents:=true` includes one per avatar): the
# perception, decision and control nodes of the avatar NAME under its namespace
# (/NAME/gaze/state, /NAME/attention/request, /NAME/head/joint_states; nodes NAME/perception,
# NAME/decision, NAME/control). The environment renders its eyes (/NAME/env/left/image, ...)
# and gives its seat (/NAME/body/odometry); the scene and the speaker are the group's.
#   cambio look --agent bob --object carol        # then bob looks at carol
arguments:
  - {name: name, description: "the agent's name: an avatar of the scene"}
  - {name: head, default: "", description: "head description file, or a packaged head's name (every agent of a group has the main agent's)"}
  - {name: policy, default: thesis, description: "eye–neck coordination policy: thesis, thesis_literal or human"}
  - {name: control_rate_hz, default: 25.0, description: "the agent's control rate (Hz): how often its movement is sampled; its eyes are rendered at 15–30 Hz"}
  - {name: mode, default: social, description: "the agent's decision mode"}
  - {name: nice, default: 5, description: "how much lower than the graph's the agent's nodes' CPU priority is: the renderers of every agent's eyes come first"}
  - {name: perception_batch_s, default: 0.03, description: "the agent's perception handles its eyes' frames and the rest at most this often (s): under half a frame's period, fewer wake-ups"}
  - {name: decision_batch_s, default: 0.1, description: "the agent's decision handles what arrived (every agent's gaze) at most this often (s): one tick of its 10 Hz"}

namespace: $(arg name)

nodes:
  - name: perception
    type: perception
    nice: $(arg nice)
    batch_s: $(arg perception_batch_s)
    respawn: {delay_s: 0.5, max_retries: 5}
    parameters: {features_rate_hz: 0.0, object_cameras: [left, right],  # its own eyes
                 tick_hz: 10.0}
    remap: {/env/scene: //env/scene, /env/overview/image: //env/overview/image,
            /env/overview/depth: //env/overview/depth}   # the scene's one overview camera

  - name: decision
    type: decision
    nice: $(arg nice)
    batch_s: $(arg decision_batch_s)
    respawn: {delay_s: 1.0, max_retries: 5}
    parameters: {mode: $(arg mode), agent_name: $(arg name), agents: true, head: $(arg head),
                 recognize: false, rate_hz: 10.0}
    remap: {/env/scene: //env/scene, /meeting/speaker: //meeting/speaker}

  - name: control
    type: control
    nice: $(arg nice)
    respawn: {delay_s: 0.5, max_retries: 5}
    parameters: {backend: sim, head: $(arg head), policy: $(arg policy),
                 rate_hz: $(arg control_rate_hz), gaze_state_rate_hz: 10.0,
                 joint_state_rate_hz: 5.0}
