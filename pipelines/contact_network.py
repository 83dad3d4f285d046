r"""Contact network: a tube along every contact (grain centre to grain centre; to the contact point for a grain
on a wall), its radius and colour growing with the normal force [N], with the bucket wall. Seen along the
periodic depth (y), framed on the bed: the force chains and how the suction unloads them under the wall tip.

In situ:  caisson run SCENE --catalyst pipelines/contact_network.py    -> images/contacts_<step>.png
Offline:  pvbatch pipelines/contact_network.py RUN_DIR [OUT_DIR]       (reads RUN_DIR/extracts/)
Colour map: normal force 'Inferno (matplotlib)' (the tests look for it). Tube radius: from 5% of the mean
grain-grain contact length (about a diameter) for the weakest contact to 8 times that for the strongest.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import caisson_pv as cv  # noqa: E402
from paraview.simple import *  # noqa: E402,F401,F403

cv.setup(__file__)
options = cv.options
RequestDataDescription = cv.request(bucket=[], contacts=[("normal_force", cv.CELL), ("wall", cv.CELL)])

bucket = cv.source("bucket")
contacts = cv.source("contacts")
cv.extracts("bucket", "contacts")

view = cv.render_view((900, 600))
cv.image(view, "contacts", (900, 600))

# Each line has its own two points, so the point values are the line's own (no averaging between contacts).
on_points = CellDatatoPointData(registrationName="contact_points", Input=contacts)
on_points.ProcessAllArrays = 0
on_points.CellDataArraytoprocess = ["normal_force"]
on_points.PassCellData = 1
tubes = Tube(registrationName="force_tubes", Input=on_points)
tubes.Scalars = ["POINTS", "normal_force"]
tubes.VaryRadius = "By Scalar"
tubes.RadiusFactor = 8.0
tubes.NumberofSides = 6  # flat-shaded: 6 sides look as round as 8; no caps (the ends meet in the grains); half the cost
tubes.Capping = 0
tube_display = cv.flat(Show(tubes, view))
f_lut = cv.colour_by(tube_display, view, "normal_force", "Inferno (matplotlib)", "normal force [N]")

wall = cv.show_wall(bucket, view)


def _mean_grain_contact_length(c):
    """Mean length of the grain-grain contacts (centre to centre, about a diameter); 0 without any."""
    import numpy as np
    from vtkmodules.util.numpy_support import vtk_to_numpy
    if c.GetNumberOfCells() == 0:
        return 0.0
    x = vtk_to_numpy(c.GetPoints().GetData()).reshape(-1, 2, 3)
    grain = vtk_to_numpy(c.GetCellData().GetArray("wall")) == 0
    if not grain.any():
        return 0.0
    return float(np.sqrt(((x[grain, 1] - x[grain, 0]) ** 2).sum(axis=1)).mean())


def update(step):
    contacts.UpdatePipeline()
    c = cv.data(contacts)
    length = _mean_grain_contact_length(c)
    if length > 0:
        tubes.Radius = 0.05 * length
        cv.rescale(f_lut, *c.GetCellData().GetArray("normal_force").GetRange())
    # The view: the bed (the contacts' bounds) and the wall across it, with room above for the wall.
    b, cb = cv.bounds(bucket), c.GetBounds()
    if c.GetNumberOfCells() == 0:
        cb = b
    if cb[0] <= cb[1]:
        top = cb[5] + 0.3 * (cb[5] - cb[4])
        if b[0] <= b[1]:
            cb = [min(cb[0], b[0]), max(cb[1], b[1]), cb[2], cb[3], min(cb[4], b[4]), min(top, max(cb[5], b[5]))]
        cv.side_camera(view, [cb[0], cb[1], cb[2], cb[3], cb[4], max(cb[5], top)])

catalyst_execute = cv.run(update)
