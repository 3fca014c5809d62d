"""Synthetic talking-face videos with ground truth, for the replication of Bettinger & Cootes (2004).

A textured 3-D head with the 68 iBUG landmarks is posed, deformed by blend shapes and rendered
with shading and sensor noise, driven by action timelines that mimic the paper's three videos.
Run ``python -m data_synth --help``.
"""

__version__ = "1.0.0"
