"""Checks the ParaView time series that `shellnewton solve` writes.

Usage: check_vtk_series.py DIR RENDER_DIR

Parses DIR/path.pvd and every .vtp it lists with Python's XML parser, decodes
the base64 arrays, and compares them with DIR/report.json and the shells
(read by RENDER_DIR/render.py): point and cell counts, times k/K, file
references, array names and every value. Exit status 0 when all agree, 1 with
the first difference on stderr.
"""

import base64
import json
import os
import sys
import xml.etree.ElementTree as ElementTree

import numpy as np

TYPES = {"Float64": "<f8", "Int32": "<i4", "UInt64": "<u8"}
QUANTITIES = ["w_mem", "w_bend", "det_a", "tr_a"]


def fail(message):
    sys.stderr.write("check_vtk_series: %s\n" % message)
    sys.exit(1)


def decode(array, expected_count):
    raw = base64.b64decode(array.text.strip(), validate=True)
    size = int(np.frombuffer(raw[:8], dtype="<u8")[0])
    if size != len(raw) - 8:
        fail("%s: header says %d bytes, the array has %d" % (array.get("Name"), size, len(raw) - 8))
    values = np.frombuffer(raw[8:], dtype=TYPES[array.get("type")])
    if values.size != expected_count:
        fail("%s: %d values, expected %d" % (array.get("Name"), values.size, expected_count))
    return values


def check_shell(path, report, vertices, faces, properties):
    root = ElementTree.parse(path).getroot()
    if root.get("type") != "PolyData" or root.get("byte_order") != "LittleEndian" or \
            root.get("header_type") != "UInt64":
        fail("%s: not little-endian PolyData with UInt64 headers" % path)
    piece = root.find("PolyData/Piece")
    n, m = int(piece.get("NumberOfPoints")), int(piece.get("NumberOfPolys"))
    if (n, m) != (report["vertices"], report["faces"]):
        fail("%s: %d points and %d polys, the report says %d and %d" % (path, n, m, report["vertices"],
                                                                     report["faces"]))
    points = decode(piece.find("Points/DataArray"), 3 * n).reshape(n, 3)
    arrays = {a.get("Name"): a for a in piece.find("Polys")}
    connectivity = decode(arrays["connectivity"], 3 * m).reshape(m, 3)
    offsets = decode(arrays["offsets"], m)
    cells = piece.find("CellData")
    names = [a.get("Name") for a in cells]
    if names != QUANTITIES or cells.get("Scalars") != QUANTITIES[0]:
        fail("%s: cell arrays %s, expected %s" % (path, names, QUANTITIES))
    if not np.array_equal(points, vertices) or not np.array_equal(connectivity, faces) or \
            not np.array_equal(offsets, 3 * np.arange(1, m + 1)):
        fail("%s: points, connectivity or offsets differ from the PLY shell" % path)
    for array in cells:
        if not np.array_equal(decode(array, m), properties[array.get("Name")]):
            fail("%s: cell data %s differs from the PLY face property" % (path, array.get("Name")))


def main(directory, render_dir):
    sys.path.insert(0, render_dir)
    import render  # its PLY reader: an independent reading of the shells

    with open(os.path.join(directory, "report.json"), encoding="utf-8") as file:
        report = json.load(file)
    steps = report["steps"]
    collection = ElementTree.parse(os.path.join(directory, "path.pvd")).getroot()
    if collection.get("type") != "Collection":
        fail("path.pvd: not a Collection")
    datasets = collection.findall("Collection/DataSet")
    expected = [name[:-4] + ".vtp" for name in report["shells"]]
    if [d.get("file") for d in datasets] != expected:
        fail("path.pvd lists %s, expected %s" % ([d.get("file") for d in datasets], expected))
    for k, dataset in enumerate(datasets):
        if float(dataset.get("timestep")) != k / steps:
            fail("path.pvd: timestep %s of shell %d, expected %r" % (dataset.get("timestep"), k, k / steps))
        vertices, faces, properties = render.read_ply(os.path.join(directory, report["shells"][k]))
        check_shell(os.path.join(directory, dataset.get("file")), report, vertices, faces, properties)
    stale = sorted(set(f for f in os.listdir(directory) if f.endswith(".vtp")) - set(expected))
    if stale:
        fail("stale files not in path.pvd: %s" % stale)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        fail("usage: check_vtk_series.py DIR RENDER_DIR")
    try:
        main(sys.argv[1], sys.argv[2])
    except (OSError, ElementTree.ParseError, KeyError, ValueError, AttributeError, TypeError) as error:
        fail("%s: %s" % (type(error).__name__, error))
