"""A meeting of agents: what each agent gets as the group grows.

    python benchmarks/agents.py                          # 1, 2, 4 and 8 agents, 30 s each
    python benchmarks/agents.py --agents 4 8 --seconds 60
    python benchmarks/agents.py --agents 8 --renderers 2

For each count N, a meeting scene with N participants around a round table is generated (the
main agent at the origin and N − 1 avatars, each facing the table's centre) and launched as
``cambio launch meeting scene:=FILE agents:=true viewer:=false`` under pinned conditions:
decision mode social for every agent, the speaker changing every 3 s (the floor's timeline going
round the participants), 256×256 eye images with depth and identity rendered at
``--rate-hz`` (15 Hz) by ``--renderers`` eyes processes (``renderers:=N``, 1 by default; the
main agent's eyes by the environment), the main agent's control at 50 Hz and the others' at
25 Hz (``launch/agent.yaml``). After ``--warmup`` s it measures for ``--seconds``:

- each agent's eye rate: left-eye images its perception node received per second, and those
  it handled (delivered to its handler: a frame that a newer one replaced in its queue, both
  having come within one batch of the node's loop, is received but not handled); the node's
  own counters, read through ``info`` at the start and the end of the window;
- the speaker-to-listeners fixation latency: from each new speaker on ``/meeting/speaker`` to
  the moment every other agent's latest gaze state is fixated on him (``object`` names him);
  the speaker changes seen, p50, p99 and the changes that did not end so within the turn;
- the share of a listener's face time on the speaker (every gaze state sampled at 20 Hz),
  beside Vertegaal et al. 2001's 88 % (four-person conversations);
- CPU (% of one core) and memory (RSS) of each agent's own three nodes (the main agent's
  included when it is alone), of the environment and of the eyes' renderers; the whole graph's
  CPU and the load average.

Prints one table; docs/agents.md keeps the results with the command that gave them.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cambio import messages as m  # noqa: E402
from cambio.messages import topics  # noqa: E402
from cambio.runtime import GraphClient  # noqa: E402
from cambio.runtime.operations import Info  # noqa: E402
from cambio.scenario.graph import start_graph  # noqa: E402

TURN_S = 3.0
"""The pinned speaker turn (s)."""
SEAT_SPACING_M = 0.75
"""Arc length between neighbouring seats (m): the table grows with the group."""
VERTEGAAL_LISTENER_ON_SPEAKER = 0.88
"""Vertegaal et al. 2001 (CHI): the person looked at is the one listened to with p = 88 %."""
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def meeting_scene(count: int) -> dict:
    """A meeting of ``count`` participants: the main agent at the origin facing +x, the
    others evenly round a table, each facing its centre."""
    radius = max(1.0, count * SEAT_SPACING_M / (2 * math.pi))
    centre = (radius, 0.0)
    avatars = []
    for k in range(1, count):
        angle = math.pi + 2 * math.pi * k / count  # the agent's seat is angle pi
        x, y = centre[0] + radius * math.cos(angle), centre[1] + radius * math.sin(angle)
        avatars.append({"name": f"p{k}", "position": [round(x, 4), round(y, 4), 0.0],
                        "orientation_deg": [0, 0, round(math.degrees(angle + math.pi), 3)]})
    size = 2 * radius + 3.0
    return {
        "objects": [
            {"name": "floor", "shape": "plane", "size": [size, size],
             "position": [centre[0], 0.0, -1.2], "color": [0.5, 0.48, 0.45]},
            {"name": "table", "shape": "cylinder", "radius": max(0.3, radius - 0.45),
             "height": 0.05, "position": [centre[0], 0.0, -0.325], "color": [0.55, 0.36, 0.2]},
        ],
        "avatars": avatars,
        "overview": {"position": [centre[0] - radius - 1.0, -radius - 0.5, 1.5],
                     "look_at": [centre[0], 0.0, -0.2], "fov_deg": 70, "width": 512,
                     "height": 384},
    }


def cpu_s(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far (s)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return 0.0


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, math.ceil(q * len(ordered)) - 1)]


class Watch:
    """Every agent's latest gaze state, the speaker changes and the latencies to fixation."""

    def __init__(self, agents: list[str]) -> None:
        self.agents = agents
        self.latest: dict[str, m.GazeState] = {}
        self.speaker = ""
        self.changed_at = 0.0
        self.pending: set[str] = set()
        self.latencies: list[float] = []
        self.missed = 0
        self.samples: list[tuple[str, dict[str, str]]] = []  # (speaker, agent -> object)

    def on_speaker(self, msg: m.Speaker) -> None:
        if msg.name == self.speaker:
            return
        if self.pending:
            self.missed += 1
        self.speaker, self.changed_at = msg.name, time.monotonic()
        self.pending = {a for a in self.agents if a != msg.name} if msg.name else set()
        self.check()

    def on_gaze(self, agent: str, msg: m.GazeState) -> None:
        self.latest[agent] = msg
        self.check()

    def check(self) -> None:
        if not self.pending:
            return
        if all(self.latest.get(a) is not None and self.latest[a].phase == m.Phase.FIXATED
               and self.latest[a].object == self.speaker for a in self.pending):
            self.latencies.append(time.monotonic() - self.changed_at)
            self.pending = set()

    def sample(self) -> None:
        self.samples.append((self.speaker, {a: s.object for a, s in self.latest.items()}))

    def listener_share(self) -> float | None:
        """Of a listener's time on faces, the share on the speaker."""
        on_faces = on_speaker = 0
        for speaker, looks in self.samples:
            for agent, obj in looks.items():
                if speaker and agent != speaker and obj in self.agents and obj != agent:
                    on_faces += 1
                    on_speaker += obj == speaker
        return on_speaker / on_faces if on_faces else None


def measure(count: int, args: argparse.Namespace, work: Path) -> dict:
    scene = work / f"meeting_{count}.yaml"
    scene.write_text(yaml.safe_dump(meeting_scene(count), sort_keys=False))
    names = ["agent", *(f"p{k}" for k in range(1, count))]
    timeline = [[round(i * TURN_S, 3), name] for i, name in enumerate(names)]
    assignments = [f"scene:={scene}", "agents:=true", "viewer:=false",
                   f"rate_hz:={args.rate_hz}", "control_rate_hz:=50",
                   f"timeline:={timeline}",
                   f"timeline_period_s:={TURN_S * count}"]
    with start_graph("meeting", assignments, registry_timeout=60) as graph:
        expected = {"environment", "perception", "control", "decision", "floor",
                    *(f"{a}/{n}" for a in names[1:] for n in ("perception", "decision",
                                                              "control"))}
        graph.wait_for_nodes(expected, timeout=120)
        watch = Watch(names)
        with GraphClient(master=graph.master) as c:
            c.subscribe(topics.SPEAKER, m.Speaker, watch.on_speaker)
            for a in names:
                topic = topics.agent_topic("" if a == "agent" else a, topics.GAZE_STATE)
                c.subscribe(topic, m.GazeState, lambda msg, a=a: watch.on_gaze(a, msg))
            c.spin_for(args.warmup)
            nodes = c.graph_nodes()
            pids = {name: entry["pid"] for name, entry in nodes.items()}
            perception = {a: ("perception" if a == "agent" else f"{a}/perception")
                          for a in names}
            eye_topic = {a: topics.agent_topic("" if a == "agent" else a,
                                               topics.image_topic("left")) for a in names}

            def counts() -> dict[str, tuple[int, int, float]]:
                """Per agent: left-eye frames its perception received, and handled, and when
                its answer came (each agent's window is its own, between its two answers)."""
                out = {}
                for a, node in perception.items():
                    stats = c.node_request(node, Info(), timeout_s=5.0).get("stats", {})
                    eye = stats.get(eye_topic[a], {})
                    out[a] = (eye.get("received", 0), eye.get("delivered", 0), time.monotonic())
                return out

            watch.latencies.clear()
            watch.missed = 0
            watch.samples.clear()
            t0, before = time.monotonic(), counts()
            cpu0 = {n: cpu_s(p) for n, p in pids.items()}
            end = t0 + args.seconds
            while time.monotonic() < end:
                c.spin_for(0.05)
                watch.sample()
            elapsed = time.monotonic() - t0
            after = counts()
            cpu = {n: (cpu_s(p) - cpu0[n]) / elapsed for n, p in pids.items()}
            rss = {n: rss_mb(p) for n, p in pids.items()}
    rates = [(after[a][0] - before[a][0]) / (after[a][2] - before[a][2]) for a in names]
    handled = [(after[a][1] - before[a][1]) / (after[a][2] - before[a][2]) for a in names]
    own = [sum(cpu[f"{a}/{n}"] for n in ("perception", "decision", "control"))
           for a in names[1:]]
    own_rss = [sum(rss[f"{a}/{n}"] for n in ("perception", "decision", "control"))
               for a in names[1:]]
    main_own = sum(cpu[n] for n in ("perception", "decision", "control"))
    by_node = {n: statistics.mean(cpu[f"{a}/{n}"] for a in names[1:]) if count > 1 else cpu[n]
               for n in ("perception", "decision", "control")}
    return {
        "by_node": by_node,
        "count": count, "rate_min": min(rates), "rate_median": statistics.median(rates),
        "handled_min": min(handled),
        "latencies": watch.latencies, "missed": watch.missed,
        "share": watch.listener_share(),
        "agent_cpu": statistics.mean(own) if own else main_own,
        "agent_rss": statistics.mean(own_rss) if own_rss else
        sum(rss[n] for n in ("perception", "decision", "control")),
        "environment_cpu": cpu["environment"],
        "renderers_cpu": sum(v for n, v in cpu.items() if n.startswith("eyes_")),
        "total_cpu": sum(cpu.values()), "load": os.getloadavg()[0],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--agents", type=int, nargs="+", default=[1, 2, 4, 8])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--warmup", type=float, default=10.0)
    parser.add_argument("--rate-hz", type=float, default=15.0,
                        help="the eyes' render rate asked for (Hz)")
    parser.add_argument("--renderers", type=int, default=1,
                        help="how many processes render the agents' eyes")
    args = parser.parse_args()
    if min(args.agents) < 1:
        parser.error("--agents: counts of at least 1")
    if args.renderers < 1:
        parser.error("--renderers: at least 1")
    print(f"{os.cpu_count()} CPUs; speaker every {TURN_S:g} s; eyes 256×256 with depth and ids "
          f"asked at {args.rate_hz:g} Hz from {args.renderers} renderer(s); {args.seconds:g} s "
          f"measured after {args.warmup:g} s")
    header = ("agents", "eye Hz min", "eye Hz p50", "handled Hz min", "changes", "latency p50", "latency p99",
              "missed", "on speaker", "CPU/agent", "RSS/agent", "environment", "renderers",
              "all", "load")
    print(" | ".join(header))
    with tempfile.TemporaryDirectory() as tmp:
        for count in args.agents:
            r = measure(count, args, Path(tmp))
            lat = r["latencies"]
            share = f"{100 * r['share']:.0f} %" if r["share"] is not None else "—"
            print(" | ".join((
                str(r["count"]), f"{r['rate_min']:.2f}", f"{r['rate_median']:.2f}",
                f"{r['handled_min']:.2f}",
                str(len(lat) + r["missed"]), f"{percentile(lat, 0.5):.2f} s" if lat else "—",
                f"{percentile(lat, 0.99):.2f} s" if lat else "—",
                f"{r['missed']}", share, f"{100 * r['agent_cpu']:.0f} %",
                f"{r['agent_rss']:.0f} MB", f"{100 * r['environment_cpu']:.0f} %",
                f"{100 * r['renderers_cpu']:.0f} %",
                f"{100 * r['total_cpu']:.0f} %", f"{r['load']:.1f}")), flush=True)
            print("    an agent's nodes: " + ", ".join(f"{n} {100 * v:.0f} %"
                                                      for n, v in r["by_node"].items()))
    print(f"Vertegaal et al. 2001: a listener's face time on the speaker "
          f"{100 * VERTEGAAL_LISTENER_ON_SPEAKER:.0f} %")


if __name__ == "__main__":
    main()
