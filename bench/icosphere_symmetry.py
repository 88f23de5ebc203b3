#!/usr/bin/python3
"""How exactly the sphere meshes keep the icosahedron's rotation group
(docs/accuracy.md, "Symmetry"): the 60 rotations are built from the 12
valence-5 vertices; each is applied to every vertex, and the script reports
the largest distance from a rotated vertex to its nearest vertex, the spread
of the radii, and how many faces do not map onto a face of the same
orientation (0: the face list keeps the symmetry).

    /usr/bin/python3 bench/icosphere_symmetry.py build/bench/make_icosphere data/sphere \
        -o bench/results/icosphere_symmetry.json
"""
import argparse
import json
import os
import subprocess
import tempfile

import numpy as np
from scipy.spatial import cKDTree


def read_ply(path):
    """Vertices and faces of an ASCII PLY or of the binary little-endian PLY that shellnewton writes."""
    with open(path, "rb") as f:
        header = []
        while not header or header[-1] != "end_header":
            header.append(f.readline().decode().strip())
        count = {h.split()[1]: int(h.split()[2]) for h in header if h.startswith("element")}
        nv, nf = count["vertex"], count["face"]
        if any("binary_little_endian" in h for h in header):
            vertices = np.frombuffer(f.read(24 * nv), dtype="<f8").reshape(nv, 3)
            faces = np.frombuffer(f.read(13 * nf), dtype=np.dtype([("n", "u1"), ("i", "<i4", 3)]))["i"]
        else:
            lines = f.read().decode().split("\n")
            vertices = np.array([[float(t) for t in lines[i].split()[:3]] for i in range(nv)])
            faces = np.array([[int(t) for t in lines[nv + i].split()[1:4]] for i in range(nf)])
    return np.asarray(vertices, dtype=float), np.asarray(faces, dtype=int)


def rotation_group(axes):
    """The rotations mapping one adjacent pair of the 12 five-fold axes onto every adjacent pair (60)."""
    axes = axes / np.linalg.norm(axes, axis=1)[:, None]
    dots = axes @ axes[0]
    dots[0] = -2.0
    neighbour = int(np.argmax(dots))
    cosine = dots[neighbour]  # of the angle between neighbouring axes

    def frame(u, v):
        w = v - np.dot(u, v) * u
        w /= np.linalg.norm(w)
        return np.array([u, w, np.cross(u, w)]).T

    reference = frame(axes[0], axes[neighbour])
    return [frame(a, b) @ reference.T for a in axes for b in axes if abs(np.dot(a, b) - cosine) < 1e-4]


def face_key(face):
    i = int(np.argmin(face))
    return tuple(np.roll(face, -i))


def check(path):
    vertices, faces = read_ply(path)
    valence = np.bincount(faces.ravel(), minlength=len(vertices))
    rotations = rotation_group(vertices[valence == 5])
    tree = cKDTree(vertices)
    faces_set = {face_key(f) for f in faces}
    worst, unmapped = 0.0, 0
    for rotation in rotations:
        distance, image = tree.query(vertices @ rotation.T)
        worst = max(worst, float(distance.max()))
        unmapped += sum(face_key(image[f]) not in faces_set for f in faces)
    radii = np.linalg.norm(vertices, axis=1)
    return {"mesh": path, "vertices": len(vertices), "rotations": len(rotations),
            "max_symmetry_error": worst, "radius_spread": float(radii.max() - radii.min()),
            "faces_not_mapped": int(unmapped)}


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("make_icosphere", help="the make_icosphere executable (bench/icosphere.h)")
    parser.add_argument("data", help="the folder of the bundled sphere meshes")
    parser.add_argument("--levels", default="0,1,2,3,4,5")
    parser.add_argument("-o", "--output", default="bench/results/icosphere_symmetry.json")
    args = parser.parse_args()
    results = []
    with tempfile.TemporaryDirectory() as folder:
        for level in args.levels.split(","):
            mesh = os.path.join(folder, f"ico{level}.ply")
            subprocess.run([args.make_icosphere, level, "1", "1", mesh, os.path.join(folder, "unused.ply")], check=True)
            record = check(mesh)
            record["mesh"] = f"ico:{level}"
            results.append(record)
    for name in ("unitSphere1.ply", "unitSphere3.ply", "sphere_PLY_0.ply"):
        record = check(os.path.join(args.data, name))
        record["mesh"] = "sphere/" + name
        results.append(record)
    for r in results:
        print(f"{r['mesh']:24s} {r['vertices']:6d} vertices, {r['rotations']} rotations: largest symmetry error "
              f"{r['max_symmetry_error']:.2e}, radius spread {r['radius_spread']:.2e}, faces not mapped {r['faces_not_mapped']}")
    with open(args.output, "w") as f:
        json.dump(results, f, indent=2)
    print(args.output)


if __name__ == "__main__":
    main()
