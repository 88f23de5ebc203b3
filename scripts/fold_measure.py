#!/usr/bin/python3
"""Fold measure of solved shells: min |n + n'| over interior edges (n, n' the
unit normals of the two faces of an edge; 2 = flat, 0 = folded onto each
other). Usage: fold_measure.py DIR  (the shell_*.ply a solve wrote)."""
import glob
import struct
import sys

import numpy as np


def read_shell(path):
    with open(path, "rb") as f:
        header = []
        while True:
            line = f.readline().decode().strip()
            header.append(line)
            if line == "end_header":
                break
        nv = int(next(h for h in header if h.startswith("element vertex")).split()[2])
        nf = int(next(h for h in header if h.startswith("element face")).split()[2])
        face_doubles = sum(1 for h in header[header.index(next(h for h in header if h.startswith("element face"))):]
                           if h.startswith("property double"))
        v = np.frombuffer(f.read(24 * nv), dtype="<f8").reshape(nv, 3)
        faces = np.empty((nf, 3), dtype=np.int64)
        for i in range(nf):
            count = struct.unpack("<B", f.read(1))[0]
            faces[i] = struct.unpack("<%di" % count, f.read(4 * count))
            f.read(8 * face_doubles)
    return v, faces


def min_edge_normal_sum(v, faces):
    z = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    n = z / np.linalg.norm(z, axis=1)[:, None]
    edge_faces = {}
    for f, (a, b, c) in enumerate(faces):
        for p, q in ((a, b), (b, c), (c, a)):
            edge_faces.setdefault((min(p, q), max(p, q)), []).append(f)
    pairs = np.array([fs for fs in edge_faces.values() if len(fs) == 2])
    sums = np.linalg.norm(n[pairs[:, 0]] + n[pairs[:, 1]], axis=1)
    return sums.min(), int((sums < 1e-2).sum()), int((sums < 0.1).sum())


if __name__ == "__main__":
    for path in sorted(glob.glob(sys.argv[1] + "/shell_*.ply")):
        smallest, below_1e2, below_1e1 = min_edge_normal_sum(*read_shell(path))
        print("%s  min|n+n'| = %.3e  edges < 1e-2: %d  < 0.1: %d" % (path.split("/")[-1], smallest, below_1e2, below_1e1))
