# One renderer of a group's agents' eyes (`cambio launch meeting agents:=true renderers:=N`
# includes N, eyes_0 ... eyes_<N-1>): fed by /env/scene, it renders every N-th agent's eyes
# on /NAME/env/{left,right}/{image,depth}. On another machine: cambio launch meeting
# agents:=true --host workstation there (docs/agents.md).
arguments:
  - {name: index, description: "this renderer's share of the agents (0 to count - 1)"}
  - {name: count, default: 1, description: "how many renderers share the agents"}
  - {name: rate_hz, default: 30.0, description: "each agent's eye render rate (Hz)"}

nodes:
  - name: eyes_$(arg index)
    type: eyes
    respawn: {delay_s: 0.5, max_retries: 5}
    parameters: {index: $(arg index), count: $(arg count), rate_hz: $(arg rate_hz)}
