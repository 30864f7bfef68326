"""Stage 8: see a run move: ``animation.html``, a self-contained 3-D page of a run folder.

Reads only a run folder (trajectory.csv, run.json) and the topology it was made from (the
bodies' mass properties, wheels, joints and grasps; the scenario's parameter values and
plot panels); writes ``animation.html`` beside the CSV (docs/animation.md).
"""

from soagen.view.page import AnimationError, write_animation

__all__ = ["AnimationError", "write_animation"]
