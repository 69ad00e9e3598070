# The default graph with a decision node that cannot see the scene: its /env/scene is remapped
# to a topic nothing publishes, so what it looks at comes from images and depth alone (the
# attention modes' process tests). Eye cameras at 15 Hz, control at 50 Hz, features at 4 Hz, one look to learn,
# and up to 20 s for a fixation's features (a cap: they come within a second on a quiet machine).
arguments:
  - {name: memory_file, default: "", description: "the decision node's memory file"}
include:
  - {file: environment.yaml, arguments: {rate_hz: 15}}
  - {file: perception.yaml, arguments: {features_rate_hz: 4}}
  - {file: control.yaml, arguments: {rate_hz: 50}}
nodes:
  - name: decision
    type: decision
    remap: {/env/scene: /hidden/scene}
    parameters: {mode: idle, memory_file: $(arg memory_file), dwell_s: 0.2, tries: 1,
                 timeout_s: 20.0}
