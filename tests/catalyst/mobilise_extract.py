#!/usr/bin/python3
r"""Marks grains as mobilised in a saved particles extract, for the test of piping_channels' emphasis (a short
coupled run mobilises none: that takes displacements of half a diameter).

usage: mobilise_extract.py PARTICLES_DIR X0 X1 Z_MAX
  PARTICLES_DIR  the folder of one step's pieces (extracts/piping_channels/particles_<step>/*.vtp), rewritten
  grains with X0 < x < X1 and z < Z_MAX [m] get mobilised = 1; prints how many
Exit 1 when the pieces have no mobilised array or no grain lies in the box.
"""
import glob
import sys

from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader, vtkXMLPolyDataWriter


def main():
    folder, x0, x1, zmax = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
    marked = 0
    pieces = sorted(glob.glob(folder + "/*.vtp"))
    for f in pieces:
        r = vtkXMLPolyDataReader()
        r.SetFileName(f)
        r.Update()
        p = r.GetOutput()
        m = p.GetPointData().GetArray("mobilised")
        if m is None:
            print("%s: no mobilised array" % f)
            return 1
        x = vtk_to_numpy(p.GetPoints().GetData())
        for i in range(p.GetNumberOfPoints()):
            if x0 < x[i, 0] < x1 and x[i, 2] < zmax:
                m.SetValue(i, 1.0)
                marked += 1
        w = vtkXMLPolyDataWriter()
        w.SetFileName(f)
        w.SetInputData(p)
        if not w.Write():
            print("%s: cannot write" % f)
            return 1
    print("%d grains marked mobilised in %d pieces under %s" % (marked, len(pieces), folder))
    return 0 if marked > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
