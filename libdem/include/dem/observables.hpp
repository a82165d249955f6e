// What a recording and a simulation measured the same way are compared by (the explain loop's inputs):
// the load-frame curves, and per increment the fields of the DVC. Every observable carries the
// recording's own uncertainty of it, so misfits are in units of what the measurement can tell apart.
//
// Curve observables: shear stress and vertical displacement at given shear displacements (linear
// interpolation of the samples while the drive moves), the secant shear stiffness before the peak (the
// stress gained over the first 2.5, 5 and 10 % of the last curve point's displacement, per mm), the peak
// stress and where it is, and the stress drop over every scan pause (in per cent of the stress the
// pause began at). Their uncertainty is the curve's own scatter: the RMS of the moving samples about a
// running mean over five neighbours (at least 0.5 % of the largest stress, 1 um); a pause's, that of its
// own samples; the stiffness's, two samples' scatter over its displacement.
//
// Field observables of one increment, over the shear area (the upper box's inside, away from its walls):
// profiles of gamma_xz and of the volumetric strain over height bins, the shear band's centre and
// thickness (the heights where |gamma_xz| is at least half its peak), the near-wall versus centre
// contrast of the x displacement (mean of the strip next to the walls minus the centre's, voxels), and
// the left-right asymmetry of the volumetric strain (right third minus left third). Their uncertainty
// follows from the DVC's predicted error of each point (from noise and texture): a strain fitted over
// 3 x 3 x 3 points of spacing h has sigma_grad ~ sigma_u / (h sqrt(18)); a bin mean over N points,
// whose windows overlap, counts N / 9 independent ones.
//
// The grains' rotation profile of each increment, from the clumps found in its scans, is in
// dem/grains.hpp (GrainRotations).
#pragma once

#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "dic/correlation.hpp"
#include "dic/strain.hpp"

namespace dem {

class ObservableError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct LoadCurve {
  std::vector<double> shear_mm;  // never decreasing
  std::vector<double> stress_kpa;
  std::vector<double> vertical_mm;  // up positive
  std::vector<uint8_t> paused;      // 1 while the drive waits for a scan
};

// Reads a load-frame CSV whose header names the shear displacement (shear_disp_mm or
// shear_displacement_mm), the shear stress (shear_stress_kpa) and the vertical displacement
// (vertical_disp_mm or vertical_displacement_mm), and optionally `paused`; other columns are ignored.
// Throws ObservableError naming the file, the line and the reason: a missing column, a value that is
// not a finite number, a shear displacement that goes backwards, fewer than 3 rows.
LoadCurve ReadLoadCurve(const std::string& path);

struct Observable {
  std::string name;       // shear_stress, vertical_displacement, pre_peak_stiffness, peak_stress, peak_at,
                          // pause_drop, gamma_xz, volumetric, band_centre, band_thickness, wall_contrast,
                          // asymmetry, platen_tilt (cmd_explain, one per scan), grain_rotation
                          // (dem/grains.hpp)
  std::string region;     // where: "global", "at 1.5 mm", "pause C", "z 4.0-4.5 mm", "near walls", ...
  std::string increment;  // "" for the curves, else "A-B", ...
  std::string unit;
  double at = 0.0;  // where along its axis: the shear displacement (mm) or the bin's height (mm)
  double value = 0.0;
  double sigma = 0.0;  // the recording's uncertainty of it (> 0)
};

std::vector<Observable> CurveObservables(const LoadCurve& curve, const std::vector<double>& at_mm);

// Linear interpolation of y(x) at a, x never decreasing; NaN outside [x.front(), x.back()].
double Interpolate(const std::vector<double>& x, const std::vector<double>& y, double a);

// Where the field lies in the simulation's frame, and the bins of its profiles (mm).
struct FieldFrame {
  std::array<double, 3> origin_mm{};  // centre of voxel (0, 0, 0)
  std::array<double, 3> voxel_mm{1.0, 1.0, 1.0};
  std::array<double, 2> x_mm{};  // the shear area
  std::array<double, 2> y_mm{};
  std::vector<double> z_edges_mm;  // profile bins, increasing
  double wall_strip_mm = 1.0;      // the near-wall strip's width
};

// The observables of one increment. Points that did not converge are left out; a bin with fewer than
// 4 points gives no profile value.
std::vector<Observable> FieldObservables(const dic::DisplacementField& field, const dic::StrainField& strain,
                                         const FieldFrame& frame, const std::string& increment);

// The top platen's tilt about y in one scan, from the face where it meets the air above it (each
// column's strongest fall of grey going up, over the shear area): each column of voxels along x,
// averaged over y, gives the face's height from the grey's area over the step between the platen's
// level and the air's (which no sampling phase biases), and a straight line through those heights,
// refitted once without the columns more than five robust deviations off it, gives the tilt,
// atan(dz/dx), positive when the platen's +x end is higher (as physics.platen_tilt turns it). Its uncertainty
// is the line's slope error from the heights' scatter (doubled: the point spread ties neighbouring columns),
// at least 0.01 voxel over the span. Throws ObservableError when the scan shows no such face over the area
// (no platen in the field of view) or the heights do not lie on a line (the face is not a plane).
struct PlatenTilt {
  double tilt_rad = 0.0;
  double sigma_rad = 0.0;
  double height_mm = 0.0;  // the face's height at the span's middle
  double rms_mm = 0.0;     // the heights' scatter about the line
  int columns = 0;         // columns the line was fitted to
};
PlatenTilt MeasurePlatenTilt(const dic::Volume& scan, const FieldFrame& frame);

struct MisfitTerm {
  Observable recording;
  double simulation = 0.0;
  double z = 0.0;       // (simulation - recording) / sigma
  double weight = 0.0;  // 1 / (names x observables of this name): every name weighs the same
};

struct Misfit {
  std::vector<MisfitTerm> terms;
  double chi2 = 0.0;      // sum of weight z^2: the mean of z^2 per name, averaged over the names
  int64_t unmatched = 0;  // observables only one side has
};

// Pairs the observables by name, region and increment and weighs each residual by the recording's sigma;
// each name (a curve, a profile kind) counts the same, however many observables it has.
Misfit CompareObservables(const std::vector<Observable>& recording,
                          const std::vector<Observable>& simulation);

struct MisfitShare {
  std::string name;
  std::string region;
  std::string increment;
  double share = 0.0;  // of the misfit (sum of weight z^2)
  double worst_z = 0.0;
};

// The misfit by observable x region x increment, largest share first; profile bins are grouped into
// "below the band", "band" and "above the band" by where the recording's band is.
std::vector<MisfitShare> RankMisfit(const Misfit& misfit);

}  // namespace dem
