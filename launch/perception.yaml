# The perception node alone: fovea, features and attention targets from the environment's
# frames. Usually included by a whole graph; on its own next to `cambio launch environment`:
#   cambio launch perception vergence_source:=disparity
arguments:
  - {name: vergence_source, default: auto, description: "target depth from the Z-buffer (zbuffer), from stereo disparity (disparity), or auto: disparity with real cameras, else the Z-buffer"}
  - {name: depth_max_age_s, default: 0.5, description: "oldest depth/image frame a request may use (s)"}
  - {name: features_rate_hz, default: 2.0, description: "fovea + features rate between fixations (Hz); 0 = at fixations only"}
  - {name: object_cameras, default: [left, right, overview], description: "cameras tried in turn to find an object's visible surface (an agent of a group: its eyes only)"}

nodes:
  - name: perception
    type: perception
    required: true                          # ends the graph once its retries are used up
    respawn: {delay_s: 0.5, max_retries: 5}  # a crash is recovered from (docs/launch.md)
    parameters:
      vergence_source: $(arg vergence_source)
      depth_max_age_s: $(arg depth_max_age_s)
      features_rate_hz: $(arg features_rate_hz)
      object_cameras: $(arg object_cameras)
