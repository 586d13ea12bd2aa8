"""Read a run's trajectory.xdmf with VTK's XDMF reader, the one behind ParaView's.

    pip install vtk     # not a pymunkbed dependency
    pymunkbed run experiment --t-end 0.05 --dump 0.01 --out runs/dump
    python benchmarks/check_xdmf_vtk.py runs/dump/trajectory.xdmf

It prints the time steps ParaView would offer and, at the last one, each block:
its points, cells and arrays, and where the points lie (the particles' first and
last positions, the fluid grid's bounds), to compare with trajectory.extxyz.
"""

from __future__ import annotations

import sys

import vtk
from vtk.util.numpy_support import vtk_to_numpy


def main(path: str) -> None:
    reader = vtk.vtkXdmfReader()
    reader.SetFileName(path)
    reader.UpdateInformation()
    info = reader.GetOutputInformation(0)
    key = vtk.vtkStreamingDemandDrivenPipeline.TIME_STEPS()
    times = info.Get(key) if info.Has(key) else None
    print(f"{path}: {len(times) if times else 0} time steps" + (f", {times[0]:g} to {times[-1]:g} s" if times else ""))
    reader.UpdateTimeStep(times[-1]) if times else reader.Update()
    out = reader.GetOutputDataObject(0)
    blocks = [out.GetBlock(i) for i in range(out.GetNumberOfBlocks())] if out.IsA("vtkMultiBlockDataSet") else [out]
    for b in blocks:
        pd = b.GetPointData()
        names = [pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays())]
        line = f"  {b.GetClassName()}: {b.GetNumberOfPoints()} points, {b.GetNumberOfCells()} cells, arrays {names}"
        if b.IsA("vtkImageData"):
            line += f", bounds {tuple(round(x, 9) for x in b.GetBounds())}"
        elif b.GetNumberOfPoints():
            p = vtk_to_numpy(b.GetPoints().GetData())
            line += f", first point {p[0].tolist()}, last {p[-1].tolist()}"
        print(line)


if __name__ == "__main__":
    main(sys.argv[1])
