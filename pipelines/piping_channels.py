r"""Piping channels: the grains coloured by their accumulated displacement [m], the mobilised ones (the piping
detector's: |displacement| >= half a diameter) drawn full size with a white ring and the others smaller, so that
a channel of mobilised grains under the wall tip stands out; behind them a slice of the flow speed [m/s] through
the middle of the domain's width, and the bucket wall. Seen along the periodic depth (y).

In situ:  caisson run SCENE --catalyst pipelines/piping_channels.py     -> images/piping_<step>.png
Offline:  pvbatch pipelines/piping_channels.py RUN_DIR [OUT_DIR]        (reads RUN_DIR/extracts/)
Colour maps: speed 'Plasma (matplotlib)', displacement 'Viridis (matplotlib)' (the tests look for them).
A scene without grains gives the speed slice and the wall alone.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import caisson_pv as cv  # noqa: E402
from paraview.simple import *  # noqa: E402,F401,F403

cv.setup(__file__)
options = cv.options
RequestDataDescription = cv.request(fluid=[("velocity", cv.POINT)], bucket=[],
                                    particles=[("radius", cv.POINT), ("displacement", cv.POINT),
                                               ("mobilised", cv.POINT)])

fluid = cv.source("fluid")
bucket = cv.source("bucket")
particles = cv.source("particles")
cv.extracts("fluid", "bucket", "particles")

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

# Grains: the resting ones at 70% of their radius, the mobilised ones whole, each on a white disc 1.35 times
# its radius set one radius behind it (the camera looks along +y), which shows as a ring.
resting = Threshold(registrationName="resting_grains", Input=particles)
resting.Scalars = ["POINTS", "mobilised"]
resting.LowerThreshold, resting.UpperThreshold = -0.5, 0.5
mobilised = Threshold(registrationName="mobilised_grains", Input=particles)
mobilised.Scalars = ["POINTS", "mobilised"]
mobilised.LowerThreshold, mobilised.UpperThreshold = 0.5, 1.5
ring_src = Transform(registrationName="mobilised_rings", Input=mobilised)
ring_src.Transform = "Transform"
rings = cv.show_grains(ring_src, view, 1.35)
rings.ColorArrayName = ["POINTS", ""]
rings.AmbientColor = rings.DiffuseColor = [1.0, 1.0, 1.0]
grain_displays = [cv.flat(cv.show_grains(resting, view, 0.7)), cv.flat(cv.show_grains(mobilised, view, 1.0))]
d_lut = cv.colour_by(grain_displays[0], view, "displacement", "Viridis (matplotlib)", "displacement [m]",
                     magnitude=True)
d_lut.VectorMode = "Magnitude"
ColorBy(grain_displays[1], ("POINTS", "displacement", "Magnitude"))
GetScalarBar(d_lut, view).Position = [0.74, 0.10]  # both bars on the right, left of the speed's
GetScalarBar(u_lut, view).Position = [0.87, 0.10]

wall = cv.show_wall(bucket, view)


def update(step):
    box = cv.bounds(fluid)
    x0, x1, y0, y1, z0, z1 = box
    sl.SliceType.Origin = [0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (z0 + z1)]
    speed.UpdatePipeline()
    cv.rescale(u_lut, *speed.PointData["flow_speed"].GetRange())
    particles.UpdatePipeline()
    grains = cv.data(particles)
    GetScalarBar(d_lut, view).Visibility = int(grains.GetNumberOfPoints() > 0)
    if grains.GetNumberOfPoints() > 0:
        r = grains.GetPointData().GetArray("radius").GetRange()
        ring_src.Transform.Translate = [0.0, r[1], 0.0]
        cv.rescale(d_lut, *grains.GetPointData().GetArray("displacement").GetRange(-1))
    cv.side_camera(view, box)


catalyst_execute = cv.run(update)
