# The default graph (decision idle) with its viewer at the graph's own CPU priority (nice 0,
# where launch/viewer.yaml has 10). The viewer's tests are of the viewer: tests/test_viewer_load.py
# checks that browsers never hold the graph up, which must hold whatever CPU the viewer gets,
# and the page's tests need the viewer to answer; a viewer at a lower priority on a saturated
# machine may not draw a page, or take a click, for minutes. The eyes render at 15 Hz, control
# samples at 50 Hz and the viewer sends each view 5 times a second (30, 100 and 15 by
# default): the page shows every view changing as it does at the defaults, for less work:
# with one page open, the browser and the viewer took 1.1 cores at 15 views a second and 0.6
# at 5 (the suite runs on 2 cores).
arguments:
  - {name: viewer_port, default: 0, description: "the viewer's TCP port (0: a free one)"}
  - {name: scene, default: "", description: "scene file ('' = the default scene)"}
  - {name: recognize, default: "false", description: "recognize (or learn) what each fixation shows"}
include:
  - file: default.yaml
    arguments: {viewer: false, decision_mode: idle, recognize: $(arg recognize), scene: $(arg scene),
                rate_hz: 15, control_rate_hz: 50}
nodes:
  - name: viewer
    type: viewer
    parameters: {host: 127.0.0.1, port: $(arg viewer_port), nice: 0, fps: 5}
