"""Render the last step of a parsph XDMF file to PNG with ParaView (proof that it opens).

Usage: xvfb-run -a pvpython tools/render_paraview.py OUT/CASE.xdmf image.png [array]
"""
import sys

from paraview.simple import (ColorBy, GetActiveViewOrCreate, OpenDataFile, Render, ResetCamera,
                             SaveScreenshot, Show)

path, png = sys.argv[1], sys.argv[2]
array = sys.argv[3] if len(sys.argv) > 3 else "velocity"
reader = OpenDataFile(path)
times = list(reader.TimestepValues)
view = GetActiveViewOrCreate("RenderView")
view.ViewSize = [800, 800]
view.ViewTime = times[-1] if times else 0.0
disp = Show(reader, view)
disp.SetRepresentationType("Points")
disp.PointSize = 6
ColorBy(disp, ("POINTS", array, "Magnitude"))
disp.RescaleTransferFunctionToDataRange(True)
disp.SetScalarBarVisibility(view, True)
view.CameraPosition = [0, 0, 5]
view.CameraFocalPoint = [0, 0, 0]
view.CameraViewUp = [0, 1, 0]
ResetCamera()
Render()
SaveScreenshot(png, view)
print(f"{png}: t = {view.ViewTime}, {len(times)} steps")
