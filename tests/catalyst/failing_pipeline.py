r"""Test pipeline that renders (so images/ gets files) and then fails at step 100 with a Python error."""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "pipelines"))
import caisson_pv as cv  # noqa: E402
from paraview.simple import *  # noqa: E402,F401,F403

cv.setup(__file__)
options = cv.options
RequestDataDescription = cv.request(fluid=[("pressure", cv.POINT)])
fluid = cv.source("fluid")
view = cv.render_view((300, 200))
cv.image(view, "failing", (300, 200))
Show(Slice(Input=fluid), view)


def update(step):
    if step >= 100:
        raise RuntimeError("deliberate failure in the test pipeline at step %d" % step)
    view.ResetCamera(False)


catalyst_execute = cv.run(update)
