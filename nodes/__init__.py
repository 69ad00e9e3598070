"""The node types of cambio, one per file. Launch files name them by the keys of NODE_TYPES;
a user's own node is named ``package.module:ClassName``."""

NODE_TYPES = {
    "demo_counter": "cambio.nodes.demo:CounterTalker",
    "demo_array": "cambio.nodes.demo:ArrayTalker",
    "demo_listener": "cambio.nodes.demo:Listener",
    "environment": "cambio.nodes.environment:EnvironmentNode",
    "perception": "cambio.nodes.perception:PerceptionNode",
    "control": "cambio.nodes.control:ControlNode",
    "decision": "cambio.nodes.decision:DecisionNode",
    "navigation": "cambio.nodes.navigation:NavigationNode",
    "recorder": "cambio.nodes.recorder:RecorderNode",
    "player": "cambio.nodes.player:PlayerNode",
    "foxglove": "cambio.nodes.foxglove_bridge:FoxgloveBridgeNode",
    "viewer": "cambio.nodes.viewer:ViewerNode",
    "camera": "cambio.nodes.camera:CameraNode",
}
