#pragma once
// The path as a ParaView time series: one VTK XML PolyData file (.vtp) per
// shell with the face quantities as cell data, and a collection (.pvd) that
// lists them with their times t = k/K. Written by write_solve_output().

#include <shellnewton/mesh.h>
#include <string>
#include <vector>

namespace shellnewton::vtk {

constexpr const char* kSeriesName = "path.pvd";

/// "shell_007.vtp": shell_file_name() with the extension .vtp.
std::string shell_vtp_name(int k, int steps);

/// The .vtp file of one shell: points, triangles, and one Float64 cell array
/// per face property, in base64 (VTK's inline "binary" format).
std::string polydata(const Mesh& mesh, const std::vector<FaceProperty>& face_properties);

/// The .pvd collection of `files` (shell k at timestep k/K, K = files − 1).
std::string collection(const std::vector<std::string>& files);

}  // namespace shellnewton::vtk
