"""Render one step of a parsph run with ParaView, offscreen, the way docs/postprocessing.md
does it by hand: the fluid only (a Threshold on `kind` = 0), coloured by a field, drawn as
point Gaussians of the particle spacing, walls in grey beneath.

    xvfb-run -a pvpython tools/render_paraview.py OUT/CASE.xdmf image.png [--field pressure]
        [--step last|first|INDEX | --time T] [--walls] [--size 1000 500]

The picture is framed on the fluid (with a margin of a tenth of its extent), not on the
whole domain, so tall tank walls do not shrink the water to a strip.
"""
import argparse
import json
import os

from paraview.simple import (ColorBy, GetActiveViewOrCreate, GetColorTransferFunction, OpenDataFile, Render,
                             SaveScreenshot, Show, Threshold)

ap = argparse.ArgumentParser()
ap.add_argument("xdmf")
ap.add_argument("png")
ap.add_argument("--field", default="pressure")
ap.add_argument("--step", default="last", help="last, first, or an output index (0, 1, ...)")
ap.add_argument("--time", type=float, default=None, help="the output step nearest this time (s)")
ap.add_argument("--walls", action="store_true", help="draw the wall particles in grey")
ap.add_argument("--size", type=int, nargs=2, default=[1000, 500])
args = ap.parse_args()

info = os.path.join(os.path.dirname(os.path.abspath(args.xdmf)), "run.json")
spacing = json.load(open(info))["case"]["spacing"] if os.path.exists(info) else None
reader = OpenDataFile(args.xdmf)
times = list(reader.TimestepValues) or [0.0]
if args.time is not None:
    t = min(times, key=lambda s: abs(s - args.time))
else:
    t = {"last": times[-1], "first": times[0]}.get(args.step) if args.step in ("last", "first") else times[int(args.step)]
view = GetActiveViewOrCreate("RenderView")
view.ViewSize = args.size
view.ViewTime = t
view.OrientationAxesVisibility = 0

fluid = Threshold(Input=reader, Scalars=["POINTS", "kind"])
fluid.LowerThreshold, fluid.UpperThreshold = 0, 0          # kind 0: fluid (1 wall, 2 moving wall)
shown = Show(fluid, view)
shown.SetRepresentationType("Point Gaussian")
if spacing:
    shown.GaussianRadius = 0.5 * spacing
shown.ShaderPreset = "Plain circle"
ColorBy(shown, ("POINTS", args.field, "Magnitude"))
shown.RescaleTransferFunctionToDataRange(False, True)     # the fluid's range only, not the walls'
GetColorTransferFunction(args.field).ApplyPreset("Viridis (matplotlib)", True)
shown.SetScalarBarVisibility(view, True)
if args.walls:
    walls = Threshold(Input=reader, Scalars=["POINTS", "kind"])
    walls.LowerThreshold, walls.UpperThreshold = 1, 2
    w = Show(walls, view)
    w.SetRepresentationType("Point Gaussian")
    if spacing:
        w.GaussianRadius = 0.5 * spacing
    w.ShaderPreset = "Plain circle"
    ColorBy(w, None)
    w.AmbientColor = w.DiffuseColor = [0.6, 0.6, 0.6]
# the fluid fills the picture: a parallel projection scaled to its bounds at this time (after a
# first render, which would otherwise reset the camera to the whole scene)
Render()
fluid.UpdatePipeline(t)
x0, x1, y0, y1, _, _ = fluid.GetDataInformation().GetBounds()
mx, my = 0.1 * (x1 - x0), 0.1 * (y1 - y0)
x0, x1, y0, y1 = x0 - mx, x1 + mx, y0 - my, y1 + my
view.CameraParallelProjection = 1
view.CameraFocalPoint = [(x0 + x1) / 2, (y0 + y1) / 2, 0]
view.CameraPosition = [(x0 + x1) / 2, (y0 + y1) / 2, 10]
view.CameraViewUp = [0, 1, 0]
view.CameraParallelScale = 1.08 * max((y1 - y0) / 2, (x1 - x0) / 2 * args.size[1] / args.size[0])
Render()
SaveScreenshot(args.png, view, ImageResolution=args.size)
print(f"{args.png}: t = {t}, {len(times)} output steps")
