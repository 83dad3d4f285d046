r"""Piping channels: for now (fluid only) a slice of the flow speed [m/s] through the middle of the
domain's width, with the bucket wall; the grains coloured by accumulated displacement join it when the
`particles` channel exists.

In situ:  caisson run SCENE --catalyst pipelines/piping_channels.py     -> images/piping_<step>.png
Offline:  pvbatch pipelines/piping_channels.py RUN_DIR [OUT_DIR]        (reads RUN_DIR/extracts/)
Colour map: speed 'Plasma (matplotlib)' (the tests look for it).
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import caisson_pv as cv  # noqa: E402
from paraview.simple import *  # noqa: E402,F401,F403

cv.setup(__file__)
options = cv.options
RequestDataDescription = cv.request(fluid=[("velocity", cv.POINT)], bucket=[])

fluid = cv.source("fluid")
bucket = cv.source("bucket")
cv.extracts("fluid", "bucket")

view = cv.render_view((900, 600))
cv.image(view, "piping", (900, 600))

sl = Slice(registrationName="speed_slice", Input=fluid)
sl.SliceType = "Plane"
sl.SliceType.Normal = [0.0, 1.0, 0.0]
# Colour maps are shared by name between the pipelines of one run: a named speed array keeps this one's own.
speed = Calculator(registrationName="flow_speed", Input=sl)
speed.ResultArrayName = "flow_speed"
speed.Function = "mag(velocity)"
sl_display = cv.flat(Show(speed, view))
u_lut = cv.colour_by(sl_display, view, "flow_speed", "Plasma (matplotlib)", "flow speed [m/s]")

wall = cv.show_wall(bucket, view)


def update(step):
    x0, x1, y0, y1, z0, z1 = cv.bounds(fluid)
    c = [0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (z0 + z1)]
    sl.SliceType.Origin = c
    speed.UpdatePipeline()
    lo, hi = speed.PointData["flow_speed"].GetRange()
    u_lut.RescaleTransferFunction(lo, hi if hi > lo else lo + 1e-12)
    view.CameraPosition = [c[0], y0 - 3.0 * (z1 - z0), c[2]]
    view.CameraFocalPoint = c
    view.CameraViewUp = [0.0, 0.0, 1.0]
    view.CameraParallelProjection = 1
    view.ResetCamera(x0, x1, y0, y1, z0, z1)


catalyst_execute = cv.run(update)
