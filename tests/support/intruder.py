"""An outsider's attempts on a keyed graph, with raw sockets set up by hand:
``python -m tests.support.intruder MASTER NODE GRAPH_KEYS [INTRUDER_KEYS]``.

It reads the graph's table with the graph's keys (as an insider would tell it the endpoints),
then, with INTRUDER_KEYS' pair (or no keys at all), tries to register a publisher, to subscribe
to NODE's publisher and to set one of NODE's parameters. Prints a JSON summary.
"""

from __future__ import annotations

import json
import os
import sys

import msgpack
import zmq

from cambio.runtime import security
from cambio.runtime.transport import request

WAIT_MS = 3000


def _socket(ctx: zmq.Context, kind: int, pair: security.Keys | None, server: bytes) -> zmq.Socket:
    sock = ctx.socket(kind)
    sock.setsockopt(zmq.LINGER, 0)
    if pair is not None:
        sock.curve_publickey, sock.curve_secretkey = pair.public, pair.secret
        sock.curve_serverkey = server
    return sock


def _answered(sock: zmq.Socket, payload: dict) -> bool:
    # once the peer has refused the handshake a REQ socket has no pipe: a blocking send would hang
    sock.setsockopt(zmq.SNDTIMEO, WAIT_MS)
    try:
        sock.send(msgpack.packb(payload))
    except zmq.Again:
        return False
    return bool(sock.poll(WAIT_MS))


def main(master: str, node: str, graph_keys: str, intruder_keys: str = "") -> dict:
    ctx = zmq.Context()
    os.environ[security.KEYS_ENV] = graph_keys
    table = request(ctx, master, {"op": "list"}, timeout_s=5)["nodes"]
    entry = table[node]
    master_key = security.keys().master
    node_key = security.valid_key(entry["key"])
    pair = security.load(intruder_keys) if intruder_keys else None
    os.environ[security.KEYS_ENV] = intruder_keys
    result = {}
    reg = _socket(ctx, zmq.REQ, pair, master_key)
    reg.connect(master)
    result["register_answered"] = _answered(reg, {"op": "register", "node": {
        "name": "intruder", "pid": os.getpid(), "type": "x", "pub": "tcp://10.0.0.1:9",
        "control": "", "publishes": {"/gaze/target": "cambio/GazeTarget"}, "subscribes": {}}})
    ctl = _socket(ctx, zmq.REQ, pair, node_key)
    ctl.connect(entry["control"])
    result["set_param_answered"] = _answered(ctl, {"op": "set_param", "name": "rate_hz",
                                                   "value": 1.0})
    sub = _socket(ctx, zmq.SUB, pair, node_key)
    sub.setsockopt(zmq.SUBSCRIBE, b"")
    sub.connect(entry["pub"])
    result["received"] = 1 if sub.poll(WAIT_MS) else 0
    ctx.destroy(linger=0)
    return result


if __name__ == "__main__":
    print(json.dumps(main(*sys.argv[1:])))
