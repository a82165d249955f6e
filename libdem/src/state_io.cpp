#include "dem/state_io.hpp"

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace dem {
namespace {

constexpr char kMagic[8] = {'C', 'T', 'D', 'I', 'C', 'D', 'E', 'M'};

// Writes through a temporary name, renamed at the end: a reader never sees half a file.
template <typename F>
void WriteAtomically(const std::string& path, F write) {
  const std::string temp = path + ".tmp";
  {
    std::ofstream out(temp, std::ios::binary);
    if (!out) throw StateIoError(path + ": cannot write");
    write(out);
    out.flush();
    if (!out) throw StateIoError(path + ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(temp, path, ec);
  if (ec) throw StateIoError(path + ": cannot rename into place: " + ec.message());
}

Vec3 SpherePosition(const ParticleState& s, double sign) {
  const Vec3 axis = Rotate(s.orientation, {s.half_length_mm, 0.0, 0.0});
  return {s.position_mm[0] + sign * axis[0], s.position_mm[1] + sign * axis[1], s.position_mm[2] + sign * axis[2]};
}

}  // namespace

void WriteStatesCsv(const std::vector<ParticleState>& states, const std::string& path) {
  WriteAtomically(path, [&](std::ofstream& out) {
    out << "clump,material,x_mm,y_mm,z_mm,qw,qx,qy,qz,radius_mm,half_length_mm\n";
    char line[512];
    for (const ParticleState& s : states) {
      std::snprintf(line, sizeof line, "%d,%s,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", s.clump,
                    s.material == 0 ? "sand" : "tire", s.position_mm[0], s.position_mm[1], s.position_mm[2],
                    s.orientation[0], s.orientation[1], s.orientation[2], s.orientation[3], s.radius_mm,
                    s.half_length_mm);
      out << line;
    }
  });
}

std::vector<ParticleState> ReadStatesCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw StateIoError(path + ": cannot open");
  std::string line;
  if (!std::getline(in, line) || line.rfind("clump,material,x_mm", 0) != 0) throw StateIoError(path + ": not a states CSV");
  std::vector<ParticleState> out;
  int row = 1;
  while (std::getline(in, line)) {
    ++row;
    if (line.empty()) continue;
    ParticleState s;
    char material[16] = {};
    const int n = std::sscanf(line.c_str(), "%d,%15[^,],%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &s.clump, material,
                              &s.position_mm[0], &s.position_mm[1], &s.position_mm[2], &s.orientation[0],
                              &s.orientation[1], &s.orientation[2], &s.orientation[3], &s.radius_mm, &s.half_length_mm);
    if (n != 11) throw StateIoError(path + ": line " + std::to_string(row) + ": expected 11 columns");
    s.material = std::strcmp(material, "tire") == 0 ? 1 : 0;
    out.push_back(s);
  }
  return out;
}

void WriteStatesBinary(const std::vector<ParticleState>& states, const std::string& path) {
  WriteAtomically(path, [&](std::ofstream& out) {
    out.write(kMagic, 8);
    const uint32_t version = 1;
    const uint64_t count = states.size();
    out.write(reinterpret_cast<const char*>(&version), 4);
    out.write(reinterpret_cast<const char*>(&count), 8);
    for (const ParticleState& s : states) {
      const int32_t ids[2] = {s.clump, s.material};
      const double v[9] = {s.position_mm[0], s.position_mm[1], s.position_mm[2], s.orientation[0], s.orientation[1],
                           s.orientation[2], s.orientation[3], s.radius_mm, s.half_length_mm};
      out.write(reinterpret_cast<const char*>(ids), sizeof ids);
      out.write(reinterpret_cast<const char*>(v), sizeof v);
    }
  });
}

std::vector<ParticleState> ReadStatesBinary(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw StateIoError(path + ": cannot open");
  char magic[8];
  uint32_t version = 0;
  uint64_t count = 0;
  in.read(magic, 8);
  in.read(reinterpret_cast<char*>(&version), 4);
  in.read(reinterpret_cast<char*>(&count), 8);
  if (!in || std::memcmp(magic, kMagic, 8) != 0) throw StateIoError(path + ": not a ct-dic states file");
  if (version != 1) throw StateIoError(path + ": version " + std::to_string(version) + " is not supported");
  const auto size = std::filesystem::file_size(path);
  if (size != 20 + count * (8 + 72)) throw StateIoError(path + ": truncated (" + std::to_string(count) + " clumps announced)");
  std::vector<ParticleState> out(count);
  for (ParticleState& s : out) {
    int32_t ids[2];
    double v[9];
    in.read(reinterpret_cast<char*>(ids), sizeof ids);
    in.read(reinterpret_cast<char*>(v), sizeof v);
    s.clump = ids[0];
    s.material = ids[1];
    s.position_mm = {v[0], v[1], v[2]};
    s.orientation = {v[3], v[4], v[5], v[6]};
    s.radius_mm = v[7];
    s.half_length_mm = v[8];
  }
  if (!in) throw StateIoError(path + ": read failed");
  return out;
}

namespace {
const char* kApparatusHeader =
    "part,kind,axis,outward,position_mm,a0_mm,a1_mm,b0_mm,b1_mm,cx_mm,cy_mm,radius_mm,length_mm,z0_mm,z1_mm,"
    "hole_radius_mm,hole_cx_mm,hole_cy_mm,tilt_rad,tilt_cx_mm";
// Files written before the platen could tilt.
const char* kApparatusHeaderLevel =
    "part,kind,axis,outward,position_mm,a0_mm,a1_mm,b0_mm,b1_mm,cx_mm,cy_mm,radius_mm,length_mm,z0_mm,z1_mm,"
    "hole_radius_mm,hole_cx_mm,hole_cy_mm";
const char* KindName(Wall::Kind k) {
  return k == Wall::Kind::kPlate ? "plate" : k == Wall::Kind::kCylinder ? "cylinder" : "stadium";
}
}  // namespace

void WriteApparatusCsv(const std::vector<ApparatusPart>& parts, const std::string& path) {
  WriteAtomically(path, [&](std::ofstream& out) {
    out << kApparatusHeader << "\n";
    char line[1024];
    for (const ApparatusPart& p : parts) {
      std::snprintf(line, sizeof line,
                    "%s,%s,%d,%d,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,"
                    "%.17g,%.17g\n",
                    p.part.c_str(), KindName(p.kind), p.axis, p.outward, p.position_mm, p.bound_a_mm[0],
                    p.bound_a_mm[1], p.bound_b_mm[0], p.bound_b_mm[1], p.cx_mm, p.cy_mm, p.radius_mm, p.length_mm,
                    p.z0_mm, p.z1_mm, p.hole_radius_mm, p.hole_cx_mm, p.hole_cy_mm, p.tilt_rad, p.tilt_cx_mm);
      out << line;
    }
  });
}

std::vector<ApparatusPart> ReadApparatusCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw StateIoError(path + ": cannot open");
  std::string line;
  if (!std::getline(in, line) || (line != kApparatusHeader && line != kApparatusHeaderLevel)) {
    throw StateIoError(path + ": not an apparatus CSV");
  }
  const int columns = line == kApparatusHeader ? 20 : 18;
  std::vector<ApparatusPart> out;
  int row = 1;
  while (std::getline(in, line)) {
    ++row;
    if (line.empty()) continue;
    ApparatusPart p;
    char part[32] = {};
    char kind[16] = {};
    const int n = std::sscanf(
        line.c_str(), "%31[^,],%15[^,],%d,%d,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", part,
        kind, &p.axis, &p.outward, &p.position_mm, &p.bound_a_mm[0], &p.bound_a_mm[1], &p.bound_b_mm[0],
        &p.bound_b_mm[1], &p.cx_mm, &p.cy_mm, &p.radius_mm, &p.length_mm, &p.z0_mm, &p.z1_mm, &p.hole_radius_mm,
        &p.hole_cx_mm, &p.hole_cy_mm, &p.tilt_rad, &p.tilt_cx_mm);
    if (n != columns) {
      throw StateIoError(path + ": line " + std::to_string(row) + ": expected " + std::to_string(columns) + " columns");
    }
    p.part = part;
    const std::string k = kind;
    if (k == "plate") {
      p.kind = Wall::Kind::kPlate;
    } else if (k == "cylinder") {
      p.kind = Wall::Kind::kCylinder;
    } else if (k == "stadium") {
      p.kind = Wall::Kind::kStadium;
    } else {
      throw StateIoError(path + ": line " + std::to_string(row) + ": unknown kind '" + k + "'");
    }
    if (p.axis < 0 || p.axis > 2 || (p.outward != 1 && p.outward != -1)) {
      throw StateIoError(path + ": line " + std::to_string(row) + ": axis must be 0-2 and outward +-1");
    }
    out.push_back(p);
  }
  return out;
}

void WriteStatesVtp(const std::vector<ParticleState>& states, const std::string& path) {
  WriteAtomically(path, [&](std::ofstream& out) {
    const std::size_t n = 2 * states.size();
    out << "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
        << "<PolyData>\n<Piece NumberOfPoints=\"" << n << "\" NumberOfVerts=\"" << n << "\">\n"
        << "<PointData Scalars=\"radius_mm\">\n<DataArray type=\"Float64\" Name=\"radius_mm\" format=\"ascii\">\n";
    for (const ParticleState& s : states) out << s.radius_mm << " " << s.radius_mm << "\n";
    out << "</DataArray>\n<DataArray type=\"Int32\" Name=\"material\" format=\"ascii\">\n";
    for (const ParticleState& s : states) out << s.material << " " << s.material << "\n";
    out << "</DataArray>\n<DataArray type=\"Int32\" Name=\"clump\" format=\"ascii\">\n";
    for (const ParticleState& s : states) out << s.clump << " " << s.clump << "\n";
    out << "</DataArray>\n</PointData>\n<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    char line[160];
    for (const ParticleState& s : states) {
      for (double sign : {1.0, -1.0}) {
        const Vec3 p = SpherePosition(s, sign);
        std::snprintf(line, sizeof line, "%.9g %.9g %.9g\n", p[0], p[1], p[2]);
        out << line;
      }
    }
    out << "</DataArray>\n</Points>\n<Verts>\n<DataArray type=\"Int32\" Name=\"connectivity\" format=\"ascii\">\n";
    for (std::size_t k = 0; k < n; ++k) out << k << "\n";
    out << "</DataArray>\n<DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">\n";
    for (std::size_t k = 0; k < n; ++k) out << k + 1 << "\n";
    out << "</DataArray>\n</Verts>\n</Piece>\n</PolyData>\n</VTKFile>\n";
  });
}

}  // namespace dem
