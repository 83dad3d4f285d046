r"""Hydrodynamic forces: an arrow on every grain near the bucket wall (centre within 3 mean diameters of the wall
in x, from 3 diameters below its tip up), along the fluid's force on the grain [N] and as long as
3 mean diameters x |F| / max |F| over those grains, coloured by |F|; the grains themselves as grey discs of half
their radius, and the wall. Seen along the periodic depth (y): the seepage force that lifts the grains round the
tip and inside the bucket. The view is that band, up to the top of the bed.

In situ:  caisson run SCENE --catalyst pipelines/hydrodynamic_forces.py    -> images/hydro_<step>.png
Offline:  pvbatch pipelines/hydrodynamic_forces.py RUN_DIR [OUT_DIR]       (reads RUN_DIR/extracts/)
Colour map: |hydrodynamic force| 'Viridis (matplotlib)' (the tests look for it).
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import caisson_pv as cv  # noqa: E402
from paraview.simple import *  # noqa: E402,F401,F403

cv.setup(__file__)
options = cv.options
RequestDataDescription = cv.request(bucket=[], particles=[("radius", cv.POINT), ("hydro_force", cv.POINT)])

bucket = cv.source("bucket")
particles = cv.source("particles")
cv.extracts("bucket", "particles")

view = cv.render_view((900, 600))
cv.image(view, "hydro", (900, 600))

near = Clip(registrationName="near_wall", Input=particles)
near.ClipType = "Box"
near.Exact = 1
near.Invert = 1  # keep what is inside the box
grains = cv.show_grains(near, view, 0.5)
grains.ColorArrayName = ["POINTS", ""]
grains.AmbientColor = grains.DiffuseColor = [0.6, 0.6, 0.6]

arrows = Glyph(registrationName="hydro_arrows", Input=near, GlyphType="Arrow")
arrows.OrientationArray = ["POINTS", "hydro_force"]
arrows.ScaleArray = ["POINTS", "hydro_force"]
arrows.VectorScaleMode = "Scale by Magnitude"
arrows.GlyphMode = "All Points"
arrows.GlyphType.ShaftRadius = 0.06  # twice the default: visible at a few hundred pixels
arrows.GlyphType.TipRadius = 0.15
arrow_display = cv.flat(Show(arrows, view))
h_lut = cv.colour_by(arrow_display, view, "hydro_force", "Viridis (matplotlib)", "hydrodynamic force [N]",
                     magnitude=True)
h_lut.VectorMode = "Magnitude"

wall = cv.show_wall(bucket, view)


def update(step):
    import numpy as np
    from vtkmodules.util.numpy_support import vtk_to_numpy
    particles.UpdatePipeline()
    p = cv.data(particles)
    b = cv.bounds(bucket)
    if p.GetNumberOfPoints() == 0 or b[0] > b[1]:
        return
    diameter = 2.0 * float(vtk_to_numpy(p.GetPointData().GetArray("radius")).mean())
    pb = p.GetBounds()
    near.ClipType.Position = [b[0] - 3 * diameter, pb[2] - diameter, b[4] - 3 * diameter]
    near.ClipType.Length = [b[1] - b[0] + 6 * diameter, pb[3] - pb[2] + 2 * diameter,
                            max(b[5], pb[5]) - b[4] + 4 * diameter]
    near.UpdatePipeline()
    f = cv.data(near).GetPointData().GetArray("hydro_force")
    if f is not None and f.GetNumberOfTuples() > 0:
        mag = np.sqrt((vtk_to_numpy(f) ** 2).sum(axis=1))
        arrows.ScaleFactor = 3.0 * diameter / mag.max() if mag.max() > 0 else 0.0
        cv.rescale(h_lut, float(mag.min()), float(mag.max()))
    # The view: the band round the wall, from below the tip to the top of the bed.
    cv.side_camera(view, [b[0] - 3 * diameter, b[1] + 3 * diameter, pb[2], pb[3], b[4] - 3 * diameter,
                          pb[5] + diameter])


catalyst_execute = cv.run(update)
