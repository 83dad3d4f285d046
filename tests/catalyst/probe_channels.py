r"""Test pipeline: asks for a few fields only and writes what reaches it, one JSON line per call, to
$CAISSON_RUN_DIR/probe.jsonl (test_catalyst_channels compares it with the solver's own figures).
Asked for: fluid pressure and solid_fraction; bucket force_N; particles radius, hydro_force, coordination, id and
mobilised; contacts normal_force and sliding. Everything else must stay out (after the first call)."""
import json
import os

from paraview.simple import *  # noqa: F401,F403
from paraview import catalyst

options = catalyst.Options()
options.GlobalTrigger.Frequency = 1
fluid = TrivialProducer(registrationName="fluid")
bucket = TrivialProducer(registrationName="bucket")
particles = TrivialProducer(registrationName="particles")
contacts = TrivialProducer(registrationName="contacts")


def RequestDataDescription(dd):
    f = dd.GetInputDescriptionByName("fluid")
    f.GenerateMeshOn()
    f.AddField("pressure", 0)
    f.AddField("solid_fraction", 0)
    b = dd.GetInputDescriptionByName("bucket")
    b.GenerateMeshOn()
    b.AddField("force_N", 2)
    p = dd.GetInputDescriptionByName("particles")
    p.GenerateMeshOn()
    for name in ("radius", "hydro_force", "coordination", "id", "mobilised"):
        p.AddField(name, 0)
    c = dd.GetInputDescriptionByName("contacts")
    c.GenerateMeshOn()
    c.AddField("normal_force", 1)
    c.AddField("sliding", 1)


def _arrays(fd):  # less the two ParaView adds itself
    names = (fd.GetArrayName(i) for i in range(fd.GetNumberOfArrays()))
    return sorted(n for n in names if n not in ("TimeValue", "__CatalystChannel__"))


def _grains(vtk_to_numpy):
    """Counts, sums and checks of the particles and contacts channels (the test recomputes them from the DEM)."""
    import numpy as np
    p = particles.GetClientSideObject().GetOutputDataObject(0)
    c = contacts.GetClientSideObject().GetOutputDataObject(0)
    pd, cd = p.GetPointData(), c.GetCellData()
    row = {"particles_points": p.GetNumberOfPoints(), "particles_verts": p.GetNumberOfVerts(),
           "particle_arrays": _arrays(pd), "contacts_lines": c.GetNumberOfLines(),
           "contacts_points": c.GetNumberOfPoints(), "contact_arrays": _arrays(cd)}
    if p.GetNumberOfPoints():
        x = vtk_to_numpy(p.GetPoints().GetData())
        row["position_sum"] = [float(v) for v in x.sum(axis=0)]
        if pd.GetArray("radius") is not None:
            row["radius_sum"] = float(vtk_to_numpy(pd.GetArray("radius")).sum())
        if pd.GetArray("hydro_force") is not None:
            h = vtk_to_numpy(pd.GetArray("hydro_force"))
            row["hydro_sum"] = [float(v) for v in h.sum(axis=0)]
            row["hydro_abs_mean"] = float(np.sqrt((h ** 2).sum(axis=1)).mean())
        if pd.GetArray("coordination") is not None:
            row["coordination_sum"] = int(vtk_to_numpy(pd.GetArray("coordination")).sum())
        if pd.GetArray("id") is not None:
            row["ids_in_order"] = int((vtk_to_numpy(pd.GetArray("id")) == np.arange(p.GetNumberOfPoints())).all())
        if pd.GetArray("mobilised") is not None:
            row["mobilised_sum"] = float(vtk_to_numpy(pd.GetArray("mobilised")).sum())
    if c.GetNumberOfLines():
        e = vtk_to_numpy(c.GetPoints().GetData()).reshape(-1, 2, 3)
        row["longest_line"] = float(np.sqrt(((e[:, 1] - e[:, 0]) ** 2).sum(axis=1)).max())
        if cd.GetArray("normal_force") is not None:
            row["normal_force_sum"] = float(vtk_to_numpy(cd.GetArray("normal_force")).sum())
        if cd.GetArray("sliding") is not None:
            row["sliding_sum"] = int(vtk_to_numpy(cd.GetArray("sliding")).sum())
    return row


def catalyst_execute(info):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    f = fluid.GetClientSideObject().GetOutputDataObject(0)
    b = bucket.GetClientSideObject().GetOutputDataObject(0)
    pd = f.GetPointData()
    row = {"step": info.timestep, "time": info.time,
           "points": f.GetNumberOfPoints(), "dims": list(f.GetDimensions()),
           "spacing": list(f.GetSpacing()), "origin": list(f.GetOrigin()),
           "fluid_arrays": _arrays(pd), "bucket_field_arrays": _arrays(b.GetFieldData()),
           "bucket_polys": b.GetNumberOfPolys(), "bucket_bounds": list(b.GetBounds())}
    if pd.GetArray("pressure") is not None:
        p = vtk_to_numpy(pd.GetArray("pressure"))
        row["pressure_min"], row["pressure_max"] = float(p.min()), float(p.max())
    if pd.GetArray("solid_fraction") is not None:
        row["solid_sum"] = float(vtk_to_numpy(pd.GetArray("solid_fraction")).sum())
    if b.GetFieldData().GetArray("force_N") is not None:
        row["force_N"] = list(b.GetFieldData().GetArray("force_N").GetTuple3(0))
    row.update(_grains(vtk_to_numpy))
    with open(os.path.join(os.environ["CAISSON_RUN_DIR"], "probe.jsonl"), "a") as out:
        out.write(json.dumps(row) + "\n")
