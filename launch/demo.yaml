# The demo graph: a counter talker, an array talker (~200 KB frames) and a listener.
#   cambio launch demo rate_hz:=20
# Then, in another shell: cambio topic echo /demo/heard
arguments:
  - {name: rate_hz, default: 10.0, description: "publish rate of both talkers (Hz)"}
  - {name: text, default: tick, description: "text sent with each count"}
  - {name: side, default: 256, description: "array frames are side x side x 3 uint8"}

nodes:
  - name: counter
    type: demo_counter
    parameters: {rate_hz: $(arg rate_hz), text: $(arg text)}
    respawn: {delay_s: 1.0, max_retries: 5}
  - name: camera
    type: demo_array
    parameters: {rate_hz: $(arg rate_hz), shape: [$(arg side), $(arg side), 3]}
  - name: listener
    type: demo_listener
    required: true
