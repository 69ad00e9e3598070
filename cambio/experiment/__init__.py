"""The thesis' chapter 6 reproduced on the real graph (``cambio experiment``).

- :mod:`.thesis`: Tables 6.1 and 6.2 as printed, the thesis' units and their conversions, its
  rule replayed in its units, the inconsistencies found;
- :mod:`.scenes`: the thesis head and scenes (targets where the tables put them);
- :mod:`.run`: each experiment on a launched graph, per mode, with its trajectories;
- :mod:`.rows`, :mod:`.report`, :mod:`.figures`: the rows of ``results.json`` (docs/experiments.md),
  the Markdown report, the CSV and the figures.
"""

EXPERIMENTS = ("1", "2", "3")
MODES = {"literal": ("thesis_literal", "zbuffer"), "exact": ("thesis", "zbuffer"),
         "disparity": ("thesis", "disparity")}
"""Mode -> (control policy, perception's vergence source)."""
MODES_OF = {"1": ("literal", "exact", "disparity"), "2": ("literal", "exact", "disparity"),
            "3": ("literal", "exact")}
"""The modes each experiment runs in (experiment 3 has no screen points for the baseline)."""
