"""Pictures of a solved path, drawn with matplotlib for `shellnewton render`.

Usage: render.py DIR COLOR STRIP.png SUPERIMPOSED.png

Reads DIR/report.json and the shells it lists (binary PLY with the face
properties w_mem, w_bend, det_a, tr_a, as `shellnewton solve` writes them) and
writes two PNGs: the shells side by side, coloured by COLOR, and all shells
drawn over each other, coloured by time. `shellnewton render` checks the
folder before it runs this script; the checks here only guard the reading.
The camera, colour scales and shading are explained in docs/render.md.
On failure: one line "shellnewton: ..." on stderr, exit status 1 (bad input
or a missing package) or 3 (a bug).
"""

import json
import os
import sys


class RenderError(Exception):
    """Bad input or a missing package: reported in one line, exit status 1."""


try:
    import numpy as np
    import matplotlib

    matplotlib.use("Agg")  # files only, no display needed
    import matplotlib.pyplot as plt
    from matplotlib import colors as mcolors
    from matplotlib.collections import PolyCollection
except ImportError as error:
    sys.stderr.write(
        "shellnewton: render: %s needs numpy and matplotlib (Debian: apt-get install python3-numpy "
        "python3-matplotlib): %s\n" % (sys.executable, str(error).replace("\n", " ")))
    sys.exit(1)

QUANTITIES = {
    "w_mem": "membrane energy density $W_{mem}/|\\bar T|$ of the step into each shell (log scale)",
    "w_bend": "bending energy density $W_{bend}/|\\bar T|$ of the step into each shell (log scale, not times $\\eta$)",
    "det_a": "area ratio det $A$ = $|T|^2/|\\bar T|^2$ of the step into each shell (log scale, 1: area kept)",
    "tr_a": "tr $A$ of the step into each shell (2: no stretch)",
}

PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
             "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
             "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}

# Light from the upper left, in front: (right, up, towards the viewer).
LIGHT = np.array([-0.4, 0.6, 0.7]) / np.linalg.norm([-0.4, 0.6, 0.7])
AMBIENT = 0.35


def read_ply(path):
    """Vertices (n, 3) and faces (m, 3) and the face properties of a binary little-endian triangle PLY."""
    with open(path, "rb") as file:
        data = file.read()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise RenderError("%s: not a PLY file with a header" % path)
    elements = []  # (name, count, [(property, dtype or (count dtype, item dtype))])
    for line in data[:end].decode("ascii", "replace").splitlines()[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and words[1:2] != ["binary_little_endian"]:
            raise RenderError("%s: the PLY format is %s, not binary_little_endian" % (path, " ".join(words[1:])))
        if words[0] == "element":
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property" and len(words) == 5 and words[1] == "list":
            elements[-1][2].append((words[4], (PLY_TYPES[words[2]], PLY_TYPES[words[3]])))
        elif words[0] == "property":
            elements[-1][2].append((words[2], PLY_TYPES[words[1]]))
    offset = end + len(b"end_header\n")
    tables = {}
    for name, count, properties in elements:
        fields = []
        for prop, kind in properties:
            if isinstance(kind, tuple):  # triangles only: a fixed-size list of 3
                fields += [(prop + "_count", "<" + kind[0]), (prop, "<" + kind[1], (3,))]
            else:
                fields.append((prop, "<" + kind))
        dtype = np.dtype(fields)
        if offset + count * dtype.itemsize > len(data):
            raise RenderError("%s: the file ends inside the %s element" % (path, name))
        tables[name] = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
        offset += count * dtype.itemsize
    vertex, face = tables.get("vertex"), tables.get("face")
    if vertex is None or face is None or "vertex_indices" not in face.dtype.names:
        raise RenderError("%s: no vertex or face element with vertex_indices" % path)
    if np.any(face["vertex_indices_count"] != 3):
        raise RenderError("%s: a face is not a triangle" % path)
    vertices = np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1).astype(float)
    properties = {name: face[name].astype(float) for name in QUANTITIES if name in face.dtype.names}
    return vertices, face["vertex_indices"].astype(np.int64), properties


def read_path(directory):
    with open(os.path.join(directory, "report.json"), encoding="utf-8") as file:
        report = json.load(file)
    shells = [read_ply(os.path.join(directory, name)) for name in report["shells"]]
    faces = shells[0][1]
    for (_, other, properties), name in zip(shells, report["shells"]):
        if not np.array_equal(other, faces):
            raise RenderError("%s: the connectivity differs from %s" % (name, report["shells"][0]))
        for quantity in QUANTITIES:
            if quantity not in properties or not np.all(np.isfinite(properties[quantity])):
                raise RenderError("%s: the face property %s is missing or not finite" % (name, quantity))
    return report, [s[0] for s in shells], faces, [s[2] for s in shells]


def triangle_areas(vertices, faces):
    corners = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)


def face_values(color, shells, faces, properties):
    """The quantity shown on shells 1..K (shell 0 ends no step and has none)."""
    values = []
    for k in range(1, len(shells)):
        value = properties[k][color]
        if color in ("w_mem", "w_bend"):  # per-face energies: divide by the undeformed area for a density
            value = value / triangle_areas(shells[k - 1], faces)
        values.append(value)
    return values


def colour_scale(color, values):
    """The norm, colour map, colour-bar ticks (None: the norm's own) and the
    clipped ends of a scale shared by the whole strip."""
    every = np.concatenate(values)
    if color in ("w_mem", "w_bend"):
        positive = every[every > 0]
        top = positive.max() if positive.size else 1.0
        # Log scale from the 1st percentile to the maximum: densities span
        # decades, and a few nearly rigid faces should not stretch the scale.
        bottom = max(np.percentile(positive, 1) if positive.size else top * 1e-3, top * 1e-6)
        if bottom >= top:
            bottom = top / 10
        return mcolors.LogNorm(vmin=bottom, vmax=top), plt.get_cmap("YlOrRd"), None, "min"
    # det A and tr A: diverging about the undeformed value (1, 2), symmetric
    # (in log for det A: halving and doubling the area look alike), up to the
    # 99.5th percentile of the deviation so that a few faces do not wash out
    # the rest; the colour bar marks a clipped end.
    centre = 1.0 if color == "det_a" else 2.0
    deviation = np.abs(np.log(every)) if color == "det_a" else np.abs(every - centre)
    spread = max(np.percentile(deviation, 99.5), 1e-6)
    clipped = "both" if deviation.max() > spread else "neither"
    if color == "det_a":
        ticks = np.exp(np.linspace(-spread, spread, 5))
        return mcolors.LogNorm(vmin=ticks[0], vmax=ticks[-1]), plt.get_cmap("RdBu_r"), ticks, clipped
    ticks = np.linspace(centre - spread, centre + spread, 5)
    return mcolors.Normalize(vmin=ticks[0], vmax=ticks[-1]), plt.get_cmap("RdBu_r"), ticks, clipped


class Camera:
    """One orthographic camera for every shell of the path. It looks along the
    direction in which the vertices move least (the normal of the finger's
    bending plane; sideways onto a dome that flips), tilted by `tilt` degrees
    so that the shading shows the shape. Up is the longest extent of all
    shells on the screen (the motion when that is ambiguous), oriented so that
    the vertices that move most start at the top and the least moving part
    (a fixed base) is at the bottom."""

    def __init__(self, shells, tilt=20.0):
        points = np.concatenate(shells)
        self.centre = points.mean(axis=0)
        motion = np.concatenate([v - shells[0] for v in shells[1:]])
        if np.abs(motion).max() <= 1e-12 * np.abs(points - self.centre).max():
            motion = points - self.centre  # nothing moves: look along the thinnest direction
        _, _, motion_axes = np.linalg.svd(motion, full_matrices=False)
        view = motion_axes[2]
        view = view if view[np.argmax(np.abs(view))] > 0 else -view
        plane = np.linalg.svd(np.cross(view, np.eye(3)), full_matrices=False)[2][:2]  # a basis orthogonal to view
        _, extents, spread = np.linalg.svd((points - self.centre) @ plane.T, full_matrices=False)
        up = spread[0] @ plane
        if extents[1] > 0.85 * extents[0]:  # round on the screen: let the motion be vertical
            up = motion_axes[0] - (motion_axes[0] @ view) * view
            up /= np.linalg.norm(up)
        moved = np.linalg.norm(shells[-1] - shells[0], axis=1) + sum(
            np.linalg.norm(b - a, axis=1) for a, b in zip(shells[:-1], shells[1:]))
        most = moved >= np.percentile(moved, 90)
        if (shells[0][most].mean(axis=0) - shells[0].mean(axis=0)) @ up < 0:
            up = -up
        angle = np.radians(tilt)
        right = np.cross(up, view)
        view = np.cos(angle) * view + np.sin(angle) * up  # from a little above
        up = np.cross(view, right)
        self.rows = np.stack([right, up, view])  # screen x, screen y, towards the viewer

    def project(self, vertices):
        return (vertices - self.centre) @ self.rows.T


def shaded_polygons(vertices, faces, camera):
    """Screen triangles, their depths and Lambert factors (two-sided lighting)."""
    screen = camera.project(vertices)[faces]  # (m, 3 corners, 3)
    normals = np.cross(screen[:, 1] - screen[:, 0], screen[:, 2] - screen[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    light = AMBIENT + (1 - AMBIENT) * np.abs(normals @ LIGHT)
    return screen[:, :, :2], screen[:, :, 2].mean(axis=1), light


def shade(rgba, light):
    out = np.array(rgba, dtype=float)
    out[:, :3] *= light[:, None]
    return out


def add_shell(axes, polygons, depth, rgba, **style):
    order = np.argsort(depth)  # painter's algorithm: far faces first
    axes.add_collection(PolyCollection(polygons[order], facecolors=rgba[order], edgecolors="none",
                                       antialiased=False, **style))


def frame(axes, bounds):
    (left, bottom), (right, top) = bounds
    pad = 0.03 * max(right - left, top - bottom)
    axes.set_xlim(left - pad, right + pad)
    axes.set_ylim(bottom - pad, top + pad)
    axes.set_aspect("equal")
    axes.set_axis_off()


def path_title(report, directory):
    """What was solved (the scene, else start -> end, else the folder) and how it ended."""
    def name(key):
        value = report.get(key)
        return os.path.basename(value) if isinstance(value, str) else None
    if name("scene"):
        what = name("scene")
    elif name("start") and name("end"):
        what = "%s $\\to$ %s" % (name("start"), name("end"))
    else:
        what = os.path.basename(os.path.normpath(directory))
    return "%s: E = %.6g, K = %d, $\\eta$ = %g, %s" % (what, report["path_energy"], report["steps"], report["eta"],
                                                     report["status"])


def save(figure, path):
    """Written beside `path` and renamed, so that a failure leaves an older picture intact."""
    temporary = os.path.join(os.path.dirname(path) or ".", ".%s.%d.partial.png" % (os.path.basename(path), os.getpid()))
    try:
        figure.savefig(temporary, dpi=110)
        os.replace(temporary, path)
    except OSError as error:
        raise RenderError("%s: cannot write the picture: %s" % (path, error.strerror or error)) from error
    finally:
        if os.path.exists(temporary):
            os.remove(temporary)
    plt.close(figure)


def draw_strip(path, directory, report, color, shells, faces, properties, camera):
    values = face_values(color, shells, faces, properties)
    norm, cmap, ticks, clipped = colour_scale(color, values)
    projected = [shaded_polygons(v, faces, camera) for v in shells]
    corners = np.concatenate([p[0].reshape(-1, 2) for p in projected])
    bounds = (corners.min(axis=0), corners.max(axis=0))
    width, height = bounds[1] - bounds[0]
    count = len(shells)
    panel = 2.4  # inches of panel height
    panel_width = panel * max(width / height, 0.25)
    figure = plt.figure(figsize=(count * panel_width + 1.3, panel + 1.0))
    grid = figure.add_gridspec(1, count + 1, width_ratios=[panel_width] * count + [0.18], left=0.01, right=0.92,
                               bottom=0.04, top=0.80, wspace=0.05)
    for k, (polygons, depth, light) in enumerate(projected):
        axes = figure.add_subplot(grid[0, k])
        if k == 0:
            rgba = np.tile(mcolors.to_rgba("0.75"), (len(faces), 1))  # the start ends no step: no value
            axes.set_title("$M_0$ (start)", fontsize=9)
        else:
            rgba = cmap(norm(np.maximum(values[k - 1], 1e-300) if color != "tr_a" else values[k - 1]))
            axes.set_title("$M_{%d}$" % k + (" (end)" if k == count - 1 else ""), fontsize=9)
        add_shell(axes, polygons, depth, shade(rgba, light))
        frame(axes, bounds)
    bar = figure.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), cax=figure.add_subplot(grid[0, count]),
                          extend=clipped)
    if ticks is not None:
        bar.ax.minorticks_off()
        bar.set_ticks(ticks)
        bar.set_ticklabels(["%.4g" % t for t in ticks])
    bar.ax.tick_params(labelsize=8)
    figure.suptitle(path_title(report, directory) + "\n" + QUANTITIES[color], fontsize=10)
    save(figure, path)


def draw_superimposed(path, directory, report, shells, faces, camera):
    count = len(shells)
    times = plt.get_cmap("plasma")
    polygons, depths, rgbas = [], [], []
    for k, vertices in enumerate(shells):
        shell_polygons, depth, light = shaded_polygons(vertices, faces, camera)
        rgba = np.tile(times(0.85 * k / max(count - 1, 1)), (len(faces), 1))
        polygons.append(shell_polygons)
        depths.append(depth)
        rgbas.append(shade(rgba, light))
    polygons = np.concatenate(polygons)
    # Where shells (nearly) coincide, as at fixed vertices, the later one is
    # drawn on top instead of interleaving faces of equal depth.
    extent = np.ptp(polygons.reshape(-1, 2), axis=0).max()
    depths = [depth + 1e-3 * extent * k for k, depth in enumerate(depths)]
    corners = polygons.reshape(-1, 2)
    bounds = (corners.min(axis=0), corners.max(axis=0))
    width, height = bounds[1] - bounds[0]
    figure = plt.figure(figsize=(6.0 * max(width / height, 0.4) + 1.4, 6.4))
    grid = figure.add_gridspec(1, 2, width_ratios=[1, 0.04], left=0.02, right=0.88, bottom=0.04, top=0.90,
                               wspace=0.05)
    axes = figure.add_subplot(grid[0, 0])
    add_shell(axes, polygons, np.concatenate(depths), np.concatenate(rgbas), alpha=0.45)
    frame(axes, bounds)
    norm = mcolors.BoundaryNorm(np.arange(count + 1) - 0.5, count)
    shown = mcolors.ListedColormap([times(0.85 * k / max(count - 1, 1)) for k in range(count)])
    bar = figure.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=shown), cax=figure.add_subplot(grid[0, 1]),
                          ticks=range(count))
    bar.set_label("shell $k$ (time $k/K$)", fontsize=9)
    bar.ax.tick_params(labelsize=8)
    figure.suptitle(path_title(report, directory) + "\nall shells superimposed", fontsize=10)
    save(figure, path)


def main(argv):
    if len(argv) != 5 or argv[2] not in QUANTITIES:
        raise RenderError("render.py: usage: render.py DIR w_mem|w_bend|det_a|tr_a STRIP.png SUPERIMPOSED.png")
    directory, color, strip, superimposed = argv[1:]
    report, shells, faces, properties = read_path(directory)
    camera = Camera(shells)
    draw_strip(strip, directory, report, color, shells, faces, properties, camera)
    draw_superimposed(superimposed, directory, report, shells, faces, camera)


if __name__ == "__main__":
    try:
        main(sys.argv)
    except RenderError as error:
        sys.stderr.write("shellnewton: %s\n" % error)
        sys.exit(1)
    except Exception as error:  # a bug here: still one line, and the internal-error status
        sys.stderr.write("shellnewton: internal error: render.py: %s: %s\n" % (
            type(error).__name__, str(error).replace("\n", " ")))
        sys.exit(3)
