// Particle states at the scan points: CSV (for people), a binary form (for reloading, exact) and VTK
// PolyData (.vtp, for ParaView: one point per sphere with its radius, material and clump).
#pragma once

#include <string>
#include <vector>

#include "dem/shear_test.hpp"

namespace dem {

class StateIoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Columns clump,material,x_mm,y_mm,z_mm,qw,qx,qy,qz,radius_mm,half_length_mm (17 significant digits).
void WriteStatesCsv(const std::vector<ParticleState>& states, const std::string& path);
std::vector<ParticleState> ReadStatesCsv(const std::string& path);
// "CTDICDEM" magic, version 1, count, then per clump: int32 clump, int32 material, 9 doubles
// (x, y, z, qw, qx, qy, qz, radius, half_length), little-endian.
void WriteStatesBinary(const std::vector<ParticleState>& states, const std::string& path);
std::vector<ParticleState> ReadStatesBinary(const std::string& path);
// The apparatus at a scan point: columns part,kind,axis,outward,position_mm,a0_mm,a1_mm,b0_mm,b1_mm,
// cx_mm,cy_mm,radius_mm,length_mm,z0_mm,z1_mm,hole_radius_mm,hole_cx_mm,hole_cy_mm,tilt_rad,tilt_cx_mm
// (kind: plate, cylinder, stadium); files without the last two (a level platen) are read too.
void WriteApparatusCsv(const std::vector<ApparatusPart>& parts, const std::string& path);
std::vector<ApparatusPart> ReadApparatusCsv(const std::string& path);
void WriteStatesVtp(const std::vector<ParticleState>& states, const std::string& path);

}  // namespace dem
