"""Reads the project's VTK files with readers written elsewhere, as a user's script would:
meshio for the unstructured meshes (.vtu), Kitware's VTK (the library ParaView is built on)
for the ImageData grids (.vti, which meshio does not read) and the .pvd collections (parsed by
VTK's own XML parser, each data set by VTK's reader of its kind).

    read_vtk.py FIELD FILE...

prints one JSON object a line for each file (a collection: one for each of its data sets, in
order, with its time step): the point and cell counts, the bounds of the points (x, y, z
minimum then maximum) and the values of FIELD (point or cell data, flattened; null if the
file has no such field)."""
import json, os, sys

import meshio
import numpy as np
import vtk
from vtk.util.numpy_support import vtk_to_numpy


def values(array):
    return None if array is None else vtk_to_numpy(array).ravel().tolist()


def read_with_vtk(path, field):
    reader = {'.vti': vtk.vtkXMLImageDataReader,
              '.vtu': vtk.vtkXMLUnstructuredGridReader}[os.path.splitext(path)[1]]()
    reader.SetFileName(path)
    reader.Update()
    if reader.GetErrorCode() != 0:
        sys.exit(f"{path}: VTK could not read it")
    data = reader.GetOutput()
    array = data.GetCellData().GetArray(field) or data.GetPointData().GetArray(field)
    b = data.GetBounds()
    return {'file': path, 'points': data.GetNumberOfPoints(), 'cells': data.GetNumberOfCells(),
            'bounds': [b[0], b[2], b[4], b[1], b[3], b[5]], 'field': values(array)}


def read_with_meshio(path, field):
    mesh = meshio.read(path)
    array = mesh.point_data.get(field)
    if array is None and field in mesh.cell_data:
        array = np.concatenate(mesh.cell_data[field])
    bounds = np.concatenate([mesh.points.min(axis=0), mesh.points.max(axis=0)])
    return {'file': path, 'points': len(mesh.points), 'bounds': bounds.tolist(),
            'cells': sum(len(block.data) for block in mesh.cells),
            'cell_types': sorted({block.type for block in mesh.cells}),
            'field': None if array is None else np.asarray(array).ravel().tolist()}


def read_collection(path, field):
    parser = vtk.vtkXMLDataParser()
    parser.SetFileName(path)
    if not parser.Parse():
        sys.exit(f"{path}: not XML that VTK parses")
    root = parser.GetRootElement()
    if root.GetName() != 'VTKFile' or root.GetAttribute('type') != 'Collection':
        sys.exit(f"{path}: not a VTK collection")
    collection = root.GetNestedElement(0)
    out = []
    for k in range(collection.GetNumberOfNestedElements()):
        entry = collection.GetNestedElement(k)
        file = os.path.join(os.path.dirname(path), entry.GetAttribute('file'))
        row = read_with_vtk(file, field)
        row['timestep'] = float(entry.GetAttribute('timestep'))
        row['collection'] = path
        out.append(row)
    return out


field = sys.argv[1]
for path in sys.argv[2:]:
    ext = os.path.splitext(path)[1]
    rows = (read_collection(path, field) if ext == '.pvd'
            else [read_with_meshio(path, field)] if ext == '.vtu'
            else [read_with_vtk(path, field)])
    for row in rows:
        print(json.dumps(row))
