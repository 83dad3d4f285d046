r"""Test pipeline for Catalyst under mpirun (tests/catalyst/mpi_pieces_test.sh). Every rank checks its own piece and
the pieces together, and writes what it saw to $CAISSON_RUN_DIR/pieces/rank<r>.jsonl (one JSON line per call);
rank 0's view composites every rank's slice into images/mpi_pieces_<step>.png.

Checked on every call (a failure on any rank raises on every rank, so that all of them stop together):
  - the fluid piece's extent is this rank's x-slab of the global grid (the split of domain/decomposition.cpp:
    nx / ranks cells each, the first nx % ranks ranks one more; y and z whole), and the whole extent the producer
    reports is the global grid (CAISSON_TEST_GRID="nx ny nz");
  - the fluid points summed over the ranks equal the single run's (CAISSON_TEST_POINTS, when set);
  - every grain of this rank's particles piece has its centre in the rank's slab (with
    CAISSON_MPI_REPLICATED_GRAINS=1, every grain on every rank: rank 0's piece has them all, the others none), and
    the grains summed over the ranks equal the DEM's count (CAISSON_TEST_GRAINS, when set); each id in one piece;
  - the bucket wall's mesh is on rank 0 only.
The same script runs in one process (no mpirun): one piece, the whole grid.
"""
import json
import os

from paraview.simple import *  # noqa: F401,F403
from paraview import catalyst

options = catalyst.Options()
options.ExtractsOutputDirectory = os.environ.get("CAISSON_RUN_DIR", os.getcwd())  # images/ under the run directory
options.GlobalTrigger.Frequency = 1
os.makedirs(os.path.join(options.ExtractsOutputDirectory, "images"), exist_ok=True)
fluid = TrivialProducer(registrationName="fluid")
particles = TrivialProducer(registrationName="particles")
contacts = TrivialProducer(registrationName="contacts")
bucket = TrivialProducer(registrationName="bucket")


def RequestDataDescription(dd):
    for name, fields in (("fluid", [("pressure", 0)]), ("particles", [("id", 0), ("radius", 0)]),
                         ("contacts", [("normal_force", 1)]), ("bucket", [])):
        d = dd.GetInputDescriptionByName(name)
        d.GenerateMeshOn()
        for f, assoc in fields:
            d.AddField(f, assoc)


view = CreateView("RenderView")
view.ViewSize = [800, 500]
view.OrientationAxesVisibility = 0
view.UseColorPaletteForBackground = 0
view.Background = [0.32, 0.34, 0.43]
cut = Slice(registrationName="mid_y", Input=fluid)
cut.SliceType = "Plane"
cut.SliceType.Normal = [0.0, 1.0, 0.0]
cut_display = Show(cut, view)
cut_display.Ambient, cut_display.Diffuse, cut_display.Specular = 1.0, 0.0, 0.0
ColorBy(cut_display, ("POINTS", "pressure"))
lut = GetColorTransferFunction("pressure")
lut.ApplyPreset("Viridis (matplotlib)", True)
png = CreateExtractor("PNG", view, registrationName="mpi_pieces")
png.Writer.FileName = "images/mpi_pieces_{timestep:06d}.png"
png.Writer.ImageResolution = [800, 500]


def _controller():
    from vtkmodules.vtkParallelCore import vtkMultiProcessController
    c = vtkMultiProcessController.GetGlobalController()
    return c if c is not None and c.GetNumberOfProcesses() > 1 else None


def _allreduce(values, op):
    """Every rank's values reduced element-wise (op: 'sum', 'min', 'max'); the identity in one process."""
    c = _controller()
    if c is None:
        return list(values)
    from vtkmodules.vtkCommonCore import vtkDoubleArray
    from vtkmodules.vtkParallelCore import vtkCommunicator
    s, r = vtkDoubleArray(), vtkDoubleArray()
    s.SetNumberOfTuples(len(values))
    for i, v in enumerate(values):
        s.SetValue(i, float(v))
    r.SetNumberOfTuples(len(values))
    c.AllReduce(s, r, {"sum": vtkCommunicator.SUM_OP, "min": vtkCommunicator.MIN_OP,
                       "max": vtkCommunicator.MAX_OP}[op])
    return [r.GetValue(i) for i in range(len(values))]


def catalyst_execute(info):
    import numpy as np
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as sddp
    c = _controller()
    rank, ranks = (c.GetLocalProcessId(), c.GetNumberOfProcesses()) if c else (0, 1)
    img = fluid.GetClientSideObject().GetOutputDataObject(0)
    whole = list(fluid.GetClientSideObject().GetOutputInformation(0).Get(sddp.WHOLE_EXTENT()) or [])
    ext = list(img.GetExtent())
    nx, ny, nz = (int(v) for v in os.environ["CAISSON_TEST_GRID"].split())
    base, extra = nx // ranks, nx % ranks
    lo = rank * base + min(rank, extra)
    slab = [lo, lo + base + (1 if rank < extra else 0) - 1, 0, ny - 1, 0, nz - 1]
    problems = []
    if ext != slab:
        problems.append("fluid extent %s, expected this rank's slab %s" % (ext, slab))
    if whole != [0, nx - 1, 0, ny - 1, 0, nz - 1]:
        problems.append("fluid whole extent %s, expected the global grid %s" % (whole, [0, nx - 1, 0, ny - 1, 0, nz - 1]))

    p = particles.GetClientSideObject().GetOutputDataObject(0)
    ids = vtk_to_numpy(p.GetPointData().GetArray("id")).astype(int) if p.GetNumberOfPoints() else np.zeros(0, int)
    dx, ox = img.GetSpacing()[0], img.GetOrigin()[0]
    x_lo, x_hi = ox + (ext[0] - 0.5) * dx, ox + (ext[1] + 0.5) * dx  # the slab's faces [m]
    outside = 0
    if p.GetNumberOfPoints():
        x = vtk_to_numpy(p.GetPoints().GetData())[:, 0]
        outside = int(((x < x_lo - 1e-12) | (x >= x_hi + 1e-12)).sum())
    if os.environ.get("CAISSON_MPI_REPLICATED_GRAINS") == "1" and ranks > 1:
        # Every rank holds every grain (as with --backend cuda): rank 0's piece has them all, the others none.
        if rank > 0 and p.GetNumberOfPoints():
            problems.append("replicated grains: rank %d gives %d grains (rank 0 gives them)" % (rank, p.GetNumberOfPoints()))
    elif outside:
        problems.append("%d of this rank's %d grains have their centre outside its slab [%g, %g) m"
                        % (outside, p.GetNumberOfPoints(), x_lo, x_hi))
    b = bucket.GetClientSideObject().GetOutputDataObject(0)
    if rank > 0 and b.GetNumberOfPoints():
        problems.append("rank %d has %d points of the bucket wall (rank 0 holds it)" % (rank, b.GetNumberOfPoints()))
    k = contacts.GetClientSideObject().GetOutputDataObject(0)

    # Over the ranks: counts, and a histogram of the ids (each grain once).
    totals = _allreduce([img.GetNumberOfPoints(), p.GetNumberOfPoints(), k.GetNumberOfCells(), b.GetNumberOfCells()],
                        "sum")
    n_grains = int(os.environ.get("CAISSON_TEST_GRAINS", totals[1]))
    hist = np.bincount(ids, minlength=n_grains)[:n_grains] if n_grains else np.zeros(0)
    hist = _allreduce(list(hist), "sum") if n_grains else []
    want_points = os.environ.get("CAISSON_TEST_POINTS")
    if rank == 0:
        if want_points is not None and int(totals[0]) != int(want_points):
            problems.append("fluid points over the ranks %d, the single run's %s" % (totals[0], want_points))
        if int(totals[1]) != n_grains:
            problems.append("grains over the ranks %d, the DEM has %d" % (totals[1], n_grains))
        if n_grains and (min(hist) != 1 or max(hist) != 1):
            problems.append("grain ids over the ranks: %d missing, %d in more than one piece"
                            % (sum(1 for h in hist if h == 0), sum(1 for h in hist if h > 1)))

    # The colour map over every rank's pressure (the same on all ranks), then the image (rank 0 writes it).
    pr = vtk_to_numpy(img.GetPointData().GetArray("pressure"))
    lo_hi = _allreduce([pr.min(), -pr.max()], "min")
    lut.RescaleTransferFunction(lo_hi[0], max(-lo_hi[1], lo_hi[0] + 1e-12))
    cut.SliceType.Origin = [ox + 0.5 * (nx - 1) * dx, img.GetOrigin()[1] + 0.5 * (ny - 1) * dx,
                            img.GetOrigin()[2] + 0.5 * (nz - 1) * dx]
    bx = [ox - 0.5 * dx, ox + (nx - 0.5) * dx, 0, ny * dx, img.GetOrigin()[2] - 0.5 * dx, img.GetOrigin()[2] + (nz - 0.5) * dx]
    view.CameraPosition = [0.5 * (bx[0] + bx[1]), -10.0 * (bx[5] - bx[4]), 0.5 * (bx[4] + bx[5])]
    view.CameraFocalPoint = [0.5 * (bx[0] + bx[1]), 0.5 * (bx[2] + bx[3]), 0.5 * (bx[4] + bx[5])]
    view.CameraViewUp = [0.0, 0.0, 1.0]
    view.CameraParallelProjection = 1
    view.ResetCamera(*bx)
    view.ViewTime = info.time

    row = {"step": info.timestep, "rank": rank, "ranks": ranks, "extent": ext, "whole_extent": whole,
           "fluid_points": img.GetNumberOfPoints(), "grains": p.GetNumberOfPoints(), "ids": [int(i) for i in ids],
           "contacts": k.GetNumberOfCells(), "bucket_cells": b.GetNumberOfCells(),
           "totals": {"fluid_points": int(totals[0]), "grains": int(totals[1]), "contacts": int(totals[2]),
                      "bucket_cells": int(totals[3])}, "problems": problems}
    d = os.path.join(os.environ["CAISSON_RUN_DIR"], "pieces")
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "rank%d.jsonl" % rank), "a") as f:
        f.write(json.dumps(row) + "\n")
    failed = _allreduce([len(problems)], "sum")[0]
    for m in problems:
        print("mpi_pieces: rank %d step %d: %s" % (rank, info.timestep, m))
    if failed:
        raise RuntimeError("mpi_pieces: %d problem(s) over the ranks at step %d" % (failed, info.timestep))
    # CAISSON_TEST_FAIL_ALONE="<rank> <step>": that rank alone raises at that step, after the collectives above (caisson
    # must stop every rank: the others learn of it from the run's own agreement, not from the script).
    alone = os.environ.get("CAISSON_TEST_FAIL_ALONE", "").split()
    if alone and rank == int(alone[0]) and info.timestep == int(alone[1]):
        raise RuntimeError("mpi_pieces: rank %d fails alone at step %d" % (rank, info.timestep))
