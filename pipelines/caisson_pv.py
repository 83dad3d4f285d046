r"""Shared helpers for Caisson's Catalyst pipelines (ParaView 5.11, Catalyst v2 scripts).

One script runs two ways, unchanged:
  in situ:  caisson run SCENE --catalyst pipelines/X.py        (channels come from the running solver)
  offline:  pvbatch pipelines/X.py RUN_DIR [OUT_DIR]           (channels read from RUN_DIR/extracts/)
Images go to <run dir>/images/ (offline: OUT_DIR/images/, default RUN_DIR), extracts (the channels with the
fields the script asked for) to <run dir>/extracts/<script>/ when CAISSON_CATALYST_EXTRACTS=1 (in situ). The run directory comes from CAISSON_RUN_DIR, set by caisson.

A script builds its pipeline at import with source(), render_view(), image(), extracts(), requests
only the fields it needs with request(), and defines update(step) for what changes per step (colour
ranges, seeds, camera). It ends with `catalyst_execute = run(update)` so the same update drives both modes.
"""
import glob
import os
import re
import sys

from paraview.simple import *  # noqa: F401,F403
from paraview import catalyst
from paraview.modules.vtkPVPythonCatalyst import vtkCPPythonScriptV2Helper

IN_SITU = vtkCPPythonScriptV2Helper.GetActiveInstance() is not None
POINT, CELL, FIELD = 0, 1, 2  # vtkDataObject field associations (IsFieldNeeded)

if IN_SITU:
    RUN_DIR = os.environ.get("CAISSON_RUN_DIR", os.getcwd())
    OUT_DIR = RUN_DIR
else:
    if len(sys.argv) < 2:
        sys.exit("usage: pvbatch %s RUN_DIR [OUT_DIR]   (RUN_DIR/extracts/ holds the saved extracts)" % sys.argv[0])
    RUN_DIR = os.path.abspath(sys.argv[1])
    OUT_DIR = os.path.abspath(sys.argv[2]) if len(sys.argv) > 2 else RUN_DIR

NAME = os.path.splitext(os.path.basename(__file__))[0]  # overwritten by each script (its own name)
os.makedirs(os.path.join(OUT_DIR, "images"), exist_ok=True)

options = catalyst.Options()
options.ExtractsOutputDirectory = OUT_DIR
options.GlobalTrigger.Frequency = 1  # caisson calls the pipelines every --catalyst-every steps

# Catalyst writes partitioned files (a .pvti/.pvtp index and the pieces in a folder beside it).
_EXT = {"fluid": ("pvti", "VTI", XMLPartitionedImageDataReader), "bucket": ("pvtp", "VTP", XMLPartitionedPolydataReader),
        "particles": ("pvtp", "VTP", XMLPartitionedPolydataReader), "contacts": ("pvtp", "VTP", XMLPartitionedPolydataReader)}
_sources = {}
_images = []


def _extract_dir(channel):
    """extracts/<script>/ of this script, else of any script that saved the channel."""
    pattern = "%s_*.%s" % (channel, _EXT[channel][0])
    own = os.path.join(RUN_DIR, "extracts", NAME)
    if glob.glob(os.path.join(own, pattern)):
        return own
    for d in sorted(glob.glob(os.path.join(RUN_DIR, "extracts", "*"))):
        if glob.glob(os.path.join(d, pattern)):
            return d
    return own


def _extract_files(channel):
    files = glob.glob(os.path.join(_extract_dir(channel), "%s_*.%s" % (channel, _EXT[channel][0])))
    return sorted(files, key=lambda f: int(re.findall(r"_(\d+)\.", f)[-1]))


def setup(script_file):
    """Call first: names the script (its extracts folder)."""
    global NAME
    NAME = os.path.splitext(os.path.basename(script_file))[0]


def source(channel):
    """The data of one channel: the simulation's (in situ) or the saved extracts' (offline)."""
    if IN_SITU:
        s = TrivialProducer(registrationName=channel)
    else:
        files = _extract_files(channel)
        if not files:
            sys.exit("%s: no %s extracts under %s/extracts (run with CAISSON_CATALYST_EXTRACTS=1)" %
                     (sys.argv[0], channel, RUN_DIR))
        s = _EXT[channel][2](registrationName=channel, FileName=files[0])
    _sources[channel] = s
    return s


def render_view(size=(900, 600)):
    v = CreateView("RenderView")
    v.ViewSize = list(size)
    v.OrientationAxesVisibility = 0
    v.UseColorPaletteForBackground = 0
    v.Background = [0.32, 0.34, 0.43]
    return v


def image(view, name, size=(900, 600)):
    """A PNG of `view` every active step: images/<name>_<step>.png."""
    if IN_SITU:
        e = CreateExtractor("PNG", view, registrationName=name)
        e.Writer.FileName = "images/%s_{timestep:06d}.png" % name
        e.Writer.ImageResolution = list(size)
    _images.append((view, name, list(size)))


def extracts(*channels):
    """Save the channels as VTK files (extracts/<channel>_<step>.vti|vtp) when CAISSON_CATALYST_EXTRACTS=1."""
    if not IN_SITU or os.environ.get("CAISSON_CATALYST_EXTRACTS", "0") != "1":
        return
    for c in channels:
        ext, kind, _ = _EXT[c]
        e = CreateExtractor(kind, _sources[c], registrationName="extract_" + c)
        e.Writer.FileName = "extracts/%s/%s_{timestep:06d}.%s" % (NAME, c, ext)


def request(**fields):
    """RequestDataDescription asking each channel for the named fields only, e.g.
    request(fluid=[("pressure", POINT)], bucket=[])."""
    def RequestDataDescription(dd):
        for channel, wanted in fields.items():
            d = dd.GetInputDescriptionByName(channel)
            if d is None:
                continue
            d.GenerateMeshOn()
            for name, assoc in wanted:
                d.AddField(name, assoc)
    return RequestDataDescription


def flat(display):
    """Show colours exactly as the colour map gives them (no shading), as the tests check them."""
    display.Ambient = 1.0
    display.Diffuse = 0.0
    display.Specular = 0.0
    return display


def colour_by(display, view, array, preset, title, assoc="POINTS", magnitude=False):
    """Colour a display by an array (POINTS or CELLS; a vector by its magnitude) with a named preset and a
    scalar bar on the right; returns the map."""
    from paraview.simple import ColorBy, GetColorTransferFunction, GetScalarBar
    ColorBy(display, (assoc, array, "Magnitude") if magnitude else (assoc, array))
    lut = GetColorTransferFunction(array)
    lut.ApplyPreset(preset, True)
    bar = GetScalarBar(lut, view)
    bar.Title = title
    bar.ComponentTitle = ""
    bar.WindowLocation = "Any Location"
    bar.Position = [0.86, 0.10]
    bar.ScalarBarLength = 0.8
    display.SetScalarBarVisibility(view, True)
    return lut


def show_wall(bucket, view):
    """The bucket wall as a plain grey surface."""
    from paraview.simple import Show
    wall = Show(bucket, view)
    wall.ColorArrayName = ["POINTS", ""]
    wall.DiffuseColor = [0.75, 0.75, 0.75]
    wall.AmbientColor = [0.75, 0.75, 0.75]
    return wall


def show_grains(src, view, scale=1.0):
    """Grains as flat discs of radius `radius` x scale facing the camera (Point Gaussian, 'Plain circle': one
    colour per grain, no shading). `src` needs the point array radius [m]."""
    from paraview.simple import Show
    d = Show(src, view)
    d.SetRepresentationType("Point Gaussian")
    d.ShaderPreset = "Plain circle"
    d.ScaleByArray = 1
    d.SetScaleArray = ["POINTS", "radius"]
    d.UseScaleFunction = 0  # the radius itself, not mapped through a transfer function
    d.GaussianRadius = scale
    return d


def data(src):
    """The VTK data object of a source (both modes run ParaView built-in: client and server are one)."""
    return src.GetClientSideObject().GetOutputDataObject(0)


def side_camera(view, box):
    """Look along +y (the periodic depth) at the x-z plane of `box` (xmin, xmax, ymin, ymax, zmin, zmax)."""
    x0, x1, y0, y1, z0, z1 = box
    c = [0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (z0 + z1)]
    view.CameraPosition = [c[0], y0 - 3.0 * (z1 - z0), c[2]]
    view.CameraFocalPoint = c
    view.CameraViewUp = [0.0, 0.0, 1.0]
    view.CameraParallelProjection = 1
    view.ResetCamera(x0, x1, y0, y1, z0, z1)


def rescale(lut, lo, hi):
    lut.RescaleTransferFunction(lo, hi if hi > lo else lo + 1e-12)


def bounds(src):
    return src.GetDataInformation().GetBounds()


def run(update):
    """The catalyst_execute of a script; offline, loops over the saved steps and writes the images."""
    def catalyst_execute(info):
        for view, _, _ in _images:
            view.ViewTime = info.time  # the data's time, so the producers are not asked for another
        update(info.timestep)

    if not IN_SITU and not _running_offline[0]:
        _running_offline[0] = True
        steps = [int(re.findall(r"_(\d+)\.", f)[-1]) for f in _extract_files(next(iter(_sources)))]
        os.makedirs(os.path.join(OUT_DIR, "images"), exist_ok=True)
        for step in steps:
            for c, s in _sources.items():
                f = os.path.join(_extract_dir(c), "%s_%06d.%s" % (c, step, _EXT[c][0]))
                if os.path.exists(f):
                    s.FileName = f
                s.UpdatePipeline()
            update(step)
            for view, name, size in _images:
                SaveScreenshot(os.path.join(OUT_DIR, "images", "%s_%06d.png" % (name, step)), view,
                               ImageResolution=size)
        print("%s: %d steps from %s/extracts -> %s/images" % (os.path.basename(sys.argv[0]), len(steps), RUN_DIR, OUT_DIR))
    return catalyst_execute


_running_offline = [False]
