// PNG maps of a section through a correlation grid: displacement magnitude with quiver arrows, shear
// strain and volumetric strain, each with a colour bar, units, a scale bar in mm and the section's
// position, drawn with dic/plot.hpp and written as PNG and SVG.
#pragma once

#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "dic/correlation.hpp"
#include "dic/plot.hpp"
#include "dic/strain.hpp"

namespace dic {

// The section's plane: xz is the vertical section along the shear direction (x), as in the reference
// study's figures; yz is vertical across it; xy is horizontal.
enum class SectionPlane { kXZ, kYZ, kXY };
const char* ToString(SectionPlane plane);
bool SectionPlaneFromString(const std::string& name, SectionPlane* plane);

struct SectionSpec {
  SectionPlane plane = SectionPlane::kXZ;
  // Position along the plane's normal (y for xz, x for yz, z for xy) in reference voxels; unset: the
  // grid row nearest the middle. The nearest grid row is drawn.
  std::optional<double> at_voxel;
};
// Parses "xz", "xz@48" or "xy@120.5" (plane, optionally @ position in voxels).
bool ParseSectionSpec(const std::string& text, SectionSpec* spec);

// Colour range of one map; unset ends come from the data (2nd-98th percentile, symmetric about zero
// for diverging maps).
struct MapRange {
  std::optional<double> lo;
  std::optional<double> hi;
};
// Parses "shear=0:0.2" or "volumetric=-0.05:0.05" (map name = lo:hi) into `ranges`.
bool ParseMapRange(const std::string& text, std::map<std::string, MapRange>* ranges);

struct SectionMapOptions {
  SectionSpec section;
  // By map name: "displacement" (mm), "shear" (max shear), "volumetric", "gamma_xz".
  std::map<std::string, MapRange> ranges;
  double width_pt = fig::kPageWidthPt;  // the figure's width at print size
  std::string title_prefix;             // e.g. "A-B: "
  // A tile of a larger figure (the series overview): no title, position, scale bar, colour bar or
  // no-data key, which the larger figure gives once.
  bool tile = false;
};

// The four maps as figures, by map name; `layouts`, when given, gets where each put its map.
std::map<std::string, fig::Canvas> SectionMapFigures(
    const DisplacementField& field, const StrainField& strain, const std::array<double, 3>& spacing_mm,
    const SectionMapOptions& options, std::map<std::string, fig::MapLayout>* layouts = nullptr);

// Writes <prefix>displacement.png, <prefix>shear.png, <prefix>volumetric.png and <prefix>gamma_xz.png
// into `directory`, each with its SVG beside it (atomically, each); returns the PNGs' paths. Throws
// std::invalid_argument for a section outside the grid, VolumeIoError if a file cannot be written.
std::vector<std::string> WriteSectionMaps(const DisplacementField& field, const StrainField& strain,
                                          const std::array<double, 3>& spacing_mm,
                                          const SectionMapOptions& options, const std::string& directory,
                                          const std::string& prefix = "");

// The colour ranges WriteSectionMaps would use for this field (display units: mm, %), with the
// given ranges applied: for colour scales shared across several results (a series overview).
std::map<std::string, MapRange> SectionMapRanges(const DisplacementField& field, const StrainField& strain,
                                                 const std::array<double, 3>& spacing_mm,
                                                 const SectionMapOptions& options);

}  // namespace dic
