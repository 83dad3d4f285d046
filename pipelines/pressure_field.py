r"""Pressure field: a slice of the gauge pressure [Pa] through the middle of the domain's width, with
streamlines of the flow (coloured by speed) and the bucket wall.

In situ:  caisson run SCENE --catalyst pipelines/pressure_field.py      -> images/pressure_<step>.png
Offline:  pvbatch pipelines/pressure_field.py RUN_DIR [OUT_DIR]        (reads RUN_DIR/extracts/)
Colour maps: pressure 'Cool to Warm', speed 'Viridis (matplotlib)' (the tests look for them).
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import caisson_pv as cv  # noqa: E402
from paraview.simple import *  # noqa: E402,F401,F403

cv.setup(__file__)
options = cv.options
RequestDataDescription = cv.request(fluid=[("pressure", cv.POINT), ("velocity", cv.POINT)], bucket=[])

fluid = cv.source("fluid")
bucket = cv.source("bucket")
cv.extracts("fluid", "bucket")

view = cv.render_view((900, 600))
cv.image(view, "pressure", (900, 600))

sl = Slice(registrationName="pressure_slice", Input=fluid)
sl.SliceType = "Plane"
sl.SliceType.Normal = [0.0, 1.0, 0.0]
sl_display = cv.flat(Show(sl, view))
p_lut = cv.colour_by(sl_display, view, "pressure", "Cool to Warm", "pressure [Pa]")

streams = StreamTracer(registrationName="streamlines", Input=fluid, SeedType="Line")
streams.Vectors = ["POINTS", "velocity"]
streams.IntegrationDirection = "BOTH"
streams.SeedType.Resolution = 24
st_display = cv.flat(Show(streams, view))
st_display.LineWidth = 2.0
ColorBy(st_display, ("POINTS", "velocity", "Magnitude"))
u_lut = GetColorTransferFunction("velocity")
u_lut.ApplyPreset("Viridis (matplotlib)", True)

wall = cv.show_wall(bucket, view)


def update(step):
    x0, x1, y0, y1, z0, z1 = cv.bounds(fluid)
    c = [0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (z0 + z1)]
    sl.SliceType.Origin = c
    # Seeds along a line across the domain at mid-height: the flow outside and inside the wall.
    streams.SeedType.Point1 = [x0 + 0.02 * (x1 - x0), c[1], z0 + 0.25 * (z1 - z0)]
    streams.SeedType.Point2 = [x1 - 0.02 * (x1 - x0), c[1], z0 + 0.25 * (z1 - z0)]
    streams.MaximumStreamlineLength = 4.0 * ((x1 - x0) + (z1 - z0))
    sl.UpdatePipeline()
    lo, hi = sl.PointData["pressure"].GetRange()
    p_lut.RescaleTransferFunction(lo, hi if hi > lo else lo + 1e-12)
    streams.UpdatePipeline()
    if streams.PointData.GetArray("velocity") is not None:
        ulo, uhi = streams.PointData["velocity"].GetRange(-1)
        u_lut.RescaleTransferFunction(ulo, uhi if uhi > ulo else ulo + 1e-12)
    view.CameraPosition = [c[0], y0 - 3.0 * (z1 - z0), c[2]]
    view.CameraFocalPoint = c
    view.CameraViewUp = [0.0, 0.0, 1.0]
    view.ResetCamera(False)
    view.CameraParallelProjection = 1
    view.ResetCamera(x0, x1, y0, y1, z0, z1)


catalyst_execute = cv.run(update)
