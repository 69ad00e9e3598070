# The navigation node alone: the agent's body (/body/odometry) and walking it to goals.
#   cambio launch navigation body_start:="[1.0, -0.5, 90]"
#   cambio walk --to 2.0 1.0          # with an environment publishing /env/scene
arguments:
  - {name: body_start, default: "[0.0, 0.0, 0.0]", description: "the body's start pose [x, y, yaw_deg] (m, degrees)"}
  - {name: max_speed, default: 1.0, description: "walking speed limit (m/s, at most 1.4)"}
  - {name: rate_hz, default: 100.0, description: "odometry and walking rate (Hz)"}

nodes:
  - name: navigation
    type: navigation
    required: true                          # the body's pose: ends the graph once retries are used up
    respawn: {delay_s: 0.5, max_retries: 5}  # a respawned node carries on from the last pose
    parameters:
      start: $(arg body_start)
      max_speed: $(arg max_speed)
      rate_hz: $(arg rate_hz)
