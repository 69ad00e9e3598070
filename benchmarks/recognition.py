"""Recognition with the associative memory on a scene's objects, rendered as the agent sees them.

    python benchmarks/recognition.py [--scene launch/scenes/default.yaml] [--threshold 0.85]
                                     [--tries 3] [--runs 5]

Each lookable object of the scene (not planes; avatars by their face) is fixated exactly from
15 neck poses: neck pan −8°, −4°, 0, 4°, 8° and tilt −5°, 0, 5° around the pose that centres
the object in the head, the eyes verged on it (:func:`cambio.kinematics.solve_eyes`). Each
view is rendered headless (moderngl, EGL) and reduced to its fovea's features, as perception
does after a fixation.

Printed:

- per object, the lowest activation of its own views against its centred view, and the
  highest activation of any other object's view against it (recognition needs the first above
  the threshold and the second below it);
- an online run: all views in a random order (``--runs`` orders), each a recognition attempt
  of ``--tries`` looks of that same view; counted: recognized as the right object, recognized
  as another one (wrong), learned although known (a second view stored), an unknown object
  taken for a known one (missed), and first learns.
"""

from __future__ import annotations

import argparse

import numpy as np

from cambio.decision import AssociativeMemory, activation
from cambio.kinematics import HeadDescription, centered_neck, solve_eyes
from cambio.render import Renderer
from cambio.render.scene import load_scene
from cambio.vision.features import LAYOUT, feature_vector
from cambio.vision.fovea import binocular_fovea

PANS_DEG = (-8, -4, 0, 4, 8)
TILTS_DEG = (-5, 0, 5)
CENTRED = PANS_DEG.index(0) * len(TILTS_DEG) + TILTS_DEG.index(0)


def views(scene_path: str) -> dict[str, np.ndarray]:
    """Object name -> 15×96 feature vectors, one per neck pose."""
    scene, head = load_scene(scene_path), HeadDescription()
    renderer = Renderer(scene, head)
    points = {o.name: o.position for o in scene.objects if o.shape != "plane"}
    points.update({a.name: a.face_point(renderer.avatar_joints[a.name]) for a in scene.avatars})
    out = {}
    for name, point in points.items():
        pan0, tilt0 = centered_neck(head, point)
        rows = []
        for dp in np.radians(PANS_DEG):
            for dt in np.radians(TILTS_DEG):
                eyes = solve_eyes(head, point, pan0 + dp, tilt0 + dt)
                renderer.set_joints(dict(zip(
                    ("neck_pan", "neck_tilt", "eye_tilt", "left_eye_pan", "right_eye_pan"),
                    eyes.joints(pan0 + dp, tilt0 + dt), strict=True)))
                cams = renderer.eye_cameras()
                left, right = (renderer.render(cams[e])[0] for e in ("left", "right"))
                rows.append(feature_vector(binocular_fovea(left, right)))
        out[name] = np.array(rows)
    renderer.release()
    return out


def margins(data: dict[str, np.ndarray]) -> None:
    print(f"{'object':16s} {'own views (min)':>16s} {'others (max)':>13s}  closest other")
    for name, rows in data.items():
        ref = rows[CENTRED]
        own = activation(ref, np.delete(rows, CENTRED, axis=0)).min()
        others = {o: activation(ref, r).max() for o, r in data.items() if o != name}
        closest = max(others, key=others.get)
        print(f"{name:16s} {own:16.3f} {others[closest]:13.3f}  {closest}")


def online(data: dict[str, np.ndarray], threshold: float, tries: int, runs: int) -> None:
    totals = dict.fromkeys(("right", "wrong", "relearned", "missed", "first_learn"), 0)
    for seed in range(runs):
        order = [(n, i) for n, rows in data.items() for i in range(len(rows))]
        np.random.default_rng(seed).shuffle(order)
        memory, seen = AssociativeMemory(LAYOUT, threshold, tries), set()
        for name, i in order:
            attempt = memory.attempt(name)
            while not (outcome := attempt.look(data[name][i])).final:
                pass
            if outcome.status == "learned":
                totals["relearned" if name in seen else "first_learn"] += 1
                seen.add(name)
            elif outcome.label == name:
                totals["right"] += 1
            else:
                totals["wrong" if name in seen else "missed"] += 1
    looks = sum(totals.values())
    print(f"online, {runs} random orders of {looks // runs} views, threshold {threshold}, "
          f"tries {tries}:")
    for key, n in totals.items():
        print(f"  {key:12s} {n:5d}  ({100.0 * n / looks:.1f} %)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default="launch/scenes/default.yaml")
    ap.add_argument("--threshold", type=float, default=0.85)
    ap.add_argument("--tries", type=int, default=3)
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    data = views(args.scene)
    print(f"scene {args.scene}: {len(data)} objects, {len(PANS_DEG) * len(TILTS_DEG)} views each")
    margins(data)
    online(data, args.threshold, args.tries, args.runs)


if __name__ == "__main__":
    main()
