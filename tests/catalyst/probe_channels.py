r"""Test pipeline: asks for a few fields only and writes what reaches it, one JSON line per call, to
$CAISSON_RUN_DIR/probe.jsonl (test_catalyst_channels compares it with the solver's own figures)."""
import json
import os

from paraview.simple import *  # noqa: F401,F403
from paraview import catalyst

options = catalyst.Options()
options.GlobalTrigger.Frequency = 1
fluid = TrivialProducer(registrationName="fluid")
bucket = TrivialProducer(registrationName="bucket")


def RequestDataDescription(dd):
    f = dd.GetInputDescriptionByName("fluid")
    f.GenerateMeshOn()
    f.AddField("pressure", 0)
    f.AddField("solid_fraction", 0)
    b = dd.GetInputDescriptionByName("bucket")
    b.GenerateMeshOn()
    b.AddField("force_N", 2)


def _arrays(fd):  # less the two ParaView adds itself
    names = (fd.GetArrayName(i) for i in range(fd.GetNumberOfArrays()))
    return sorted(n for n in names if n not in ("TimeValue", "__CatalystChannel__"))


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
    with open(os.path.join(os.environ["CAISSON_RUN_DIR"], "probe.jsonl"), "a") as out:
        out.write(json.dumps(row) + "\n")
