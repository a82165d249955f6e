#include "dem/observables.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>

#include "dic/field_comparison.hpp"

namespace dem {
namespace {

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) {
    while (!cell.empty() && (cell.back() == '\r' || cell.back() == ' ')) cell.pop_back();
    while (!cell.empty() && cell.front() == ' ') cell.erase(cell.begin());
    out.push_back(cell);
  }
  return out;
}

std::string Mm(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}

// RMS of the samples about their running mean over `half` neighbours on each side.
double Scatter(const std::vector<double>& y, int half) {
  if (y.size() < 3) return 0.0;
  double sum2 = 0.0;
  for (std::size_t k = 0; k < y.size(); ++k) {
    const std::size_t a = k >= static_cast<std::size_t>(half) ? k - half : 0;
    const std::size_t b = std::min(y.size() - 1, k + half);
    double mean = 0.0;
    for (std::size_t j = a; j <= b; ++j) mean += y[j];
    mean /= static_cast<double>(b - a + 1);
    sum2 += (y[k] - mean) * (y[k] - mean);
  }
  return std::sqrt(sum2 / static_cast<double>(y.size()));
}

}  // namespace

LoadCurve ReadLoadCurve(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ObservableError(path + ": cannot open");
  std::string line;
  if (!std::getline(in, line)) throw ObservableError(path + ": empty");
  const std::vector<std::string> header = SplitCsv(line);
  const auto column = [&](std::initializer_list<const char*> names) -> int {
    for (const char* n : names) {
      for (std::size_t k = 0; k < header.size(); ++k) {
        if (header[k] == n) return static_cast<int>(k);
      }
    }
    return -1;
  };
  const int cs = column({"shear_disp_mm", "shear_displacement_mm"});
  const int ct = column({"shear_stress_kpa"});
  const int cv = column({"vertical_disp_mm", "vertical_displacement_mm"});
  const int cp = column({"paused"});
  if (cs < 0 || ct < 0 || cv < 0) {
    throw ObservableError(path +
                          ": the header must name shear_disp_mm (or shear_displacement_mm), shear_stress_kpa "
                          "and vertical_disp_mm (or vertical_displacement_mm)");
  }
  LoadCurve c;
  int row = 1;
  while (std::getline(in, line)) {
    ++row;
    if (line.empty() || line == "\r") continue;
    const std::vector<std::string> cells = SplitCsv(line);
    const auto value = [&](int col, const char* what) {
      if (col >= static_cast<int>(cells.size())) {
        throw ObservableError(path + ": line " + std::to_string(row) + ": no " + what + " column");
      }
      const std::string& text = cells[static_cast<std::size_t>(col)];
      char* end = nullptr;
      const double v = std::strtod(text.c_str(), &end);
      if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v)) {
        throw ObservableError(path + ": line " + std::to_string(row) + ": " + what + " '" + text +
                              "' is not a finite number");
      }
      return v;
    };
    const double s = value(cs, "shear displacement");
    if (!c.shear_mm.empty() && s < c.shear_mm.back() - 1e-9) {
      throw ObservableError(path + ": line " + std::to_string(row) + ": the shear displacement goes back (" +
                            std::to_string(c.shear_mm.back()) + " then " + std::to_string(s) +
                            " mm): the curve must not decrease");
    }
    c.shear_mm.push_back(s);
    c.stress_kpa.push_back(value(ct, "shear stress"));
    c.vertical_mm.push_back(value(cv, "vertical displacement"));
    c.paused.push_back(cp >= 0 ? static_cast<uint8_t>(value(cp, "paused") != 0.0) : 0);
  }
  if (c.shear_mm.size() < 3) throw ObservableError(path + ": fewer than 3 rows");
  return c;
}

double Interpolate(const std::vector<double>& x, const std::vector<double>& y, double a) {
  if (x.empty() || a < x.front() || a > x.back()) return NAN;
  const auto it = std::lower_bound(x.begin(), x.end(), a);
  const auto k = static_cast<std::size_t>(it - x.begin());
  if (k == 0) return y[0];
  const double x0 = x[k - 1], x1 = x[k];
  if (x1 <= x0) return y[k];
  const double t = (a - x0) / (x1 - x0);
  return y[k - 1] + t * (y[k] - y[k - 1]);
}

std::vector<Observable> CurveObservables(const LoadCurve& curve, const std::vector<double>& at_mm) {
  std::vector<double> s, t, v;
  for (std::size_t k = 0; k < curve.shear_mm.size(); ++k) {
    if (curve.paused.size() == curve.shear_mm.size() && curve.paused[k]) continue;
    // Equal displacements (a sample at the same place): keep the last.
    if (!s.empty() && curve.shear_mm[k] <= s.back()) {
      t.back() = curve.stress_kpa[k];
      v.back() = curve.vertical_mm[k];
      continue;
    }
    s.push_back(curve.shear_mm[k]);
    t.push_back(curve.stress_kpa[k]);
    v.push_back(curve.vertical_mm[k]);
  }
  std::vector<Observable> out;
  if (s.size() < 3) return out;
  double largest = 0.0;
  for (double x : t) largest = std::max(largest, std::abs(x));
  const double sigma_t = std::max(Scatter(t, 2), 0.005 * largest + 1e-6);
  const double sigma_v = std::max(Scatter(v, 2), 1e-3);
  for (double a : at_mm) {
    const double ta = Interpolate(s, t, a), va = Interpolate(s, v, a);
    if (!std::isfinite(ta)) continue;
    out.push_back({"shear_stress", "at " + Mm(a) + " mm", "", "kPa", a, ta, sigma_t});
    out.push_back({"vertical_displacement", "at " + Mm(a) + " mm", "", "mm", a, va, sigma_v});
  }
  // The secant shear stiffness before the peak, over the first 2.5, 5 and 10 % of the curve's extent from
  // where the drive started. The contacts' stiffness weighs more in it than in the stress later on,
  // which the friction and the dilatancy set (though the friction moves it too): a softer contact
  // hidden by more friction shows here.
  if (!at_mm.empty()) {
    for (double share : {0.025, 0.05, 0.1}) {
      const double d = share * at_mm.back();
      if (d <= 0.0 || s.front() + d > s.back()) continue;
      const double k = (Interpolate(s, t, s.front() + d) - t.front()) / d;
      out.push_back({"pre_peak_stiffness", "to " + Mm(s.front() + d) + " mm", "", "kPa/mm", s.front() + d, k,
                     std::sqrt(2.0) * sigma_t / d});
    }
  }
  // The peak of the curve smoothed over five samples (a single noisy sample is not the peak).
  std::size_t peak = 0;
  double peak_value = -1e300;
  for (std::size_t k = 0; k < t.size(); ++k) {
    const std::size_t a = k >= 2 ? k - 2 : 0, b = std::min(t.size() - 1, k + 2);
    double mean = 0.0;
    for (std::size_t j = a; j <= b; ++j) mean += t[j];
    mean /= static_cast<double>(b - a + 1);
    if (mean > peak_value) {
      peak_value = mean;
      peak = k;
    }
  }
  std::vector<double> spacing;
  for (std::size_t k = 1; k < s.size(); ++k) spacing.push_back(s[k] - s[k - 1]);
  std::nth_element(spacing.begin(), spacing.begin() + static_cast<std::ptrdiff_t>(spacing.size() / 2),
                   spacing.end());
  const double step = spacing[spacing.size() / 2];
  out.push_back({"peak_stress", "global", "", "kPa", s[peak], peak_value, sigma_t});
  out.push_back({"peak_at", "global", "", "mm", s[peak], s[peak], std::max(2.0 * step, 0.02)});
  // Pauses: the stress drop from the first to the last sample of each, once shearing has begun.
  if (curve.paused.size() == curve.shear_mm.size()) {
    for (std::size_t k = 0; k < curve.paused.size(); ++k) {
      if (!curve.paused[k]) continue;
      std::size_t end = k;
      while (end + 1 < curve.paused.size() && curve.paused[end + 1]) ++end;
      if (curve.shear_mm[k] > curve.shear_mm.front() + 1e-9 && end > k) {
        // The stress decays smoothly while the drive waits: the drop's noise is the paused samples'
        // own scatter, not the moving curve's.
        const std::vector<double> held(curve.stress_kpa.begin() + static_cast<std::ptrdiff_t>(k),
                                       curve.stress_kpa.begin() + static_cast<std::ptrdiff_t>(end) + 1);
        // The drop is a share of the stress the pause began at: a specimen that carries more stress
        // (another packing, a higher friction) loses more, and the share is what the contacts' creep
        // sets. A stress near zero would make any share; it counts as ten times the curve's noise.
        const double sigma_p =
            held.size() >= 5 ? std::max(Scatter(held, 2), 0.005 * largest + 1e-6) : sigma_t;
        const double start = std::max(std::abs(curve.stress_kpa[k]), 10.0 * sigma_t);
        out.push_back({"pause_drop", "pause at " + Mm(curve.shear_mm[k]) + " mm", "", "%", curve.shear_mm[k],
                       100.0 * (curve.stress_kpa[k] - curve.stress_kpa[end]) / start,
                       100.0 * std::sqrt(2.0) * sigma_p / start});
      }
      k = end;
    }
  }
  return out;
}

std::vector<Observable> FieldObservables(const dic::DisplacementField& field, const dic::StrainField& strain,
                                         const FieldFrame& f, const std::string& increment) {
  std::vector<Observable> out;
  if (field.points.size() != strain.points.size() || f.z_edges_mm.size() < 2) return out;
  const double h = field.step * f.voxel_mm[0];  // grid spacing (mm), for the strain's noise
  struct P {
    double x, y, z, ux, gamma, vol, sigma_u;
  };
  std::vector<P> points;
  for (std::size_t i = 0; i < field.points.size(); ++i) {
    const dic::PointResult& r = field.points[i];
    const dic::StrainPoint& e = strain.points[i];
    if (r.status != dic::PointStatus::kConverged || !e.valid) continue;
    P p;
    p.x = f.origin_mm[0] + r.position[0] * f.voxel_mm[0];
    p.y = f.origin_mm[1] + r.position[1] * f.voxel_mm[1];
    p.z = f.origin_mm[2] + r.position[2] * f.voxel_mm[2];
    if (p.x < f.x_mm[0] || p.x > f.x_mm[1] || p.y < f.y_mm[0] || p.y > f.y_mm[1]) continue;
    p.ux = r.displacement[0];
    p.gamma = e.gamma_xz;
    p.vol = e.volumetric;
    p.sigma_u = std::isfinite(r.predicted_error) && r.predicted_error > 0 ? r.predicted_error : 0.02;
    points.push_back(p);
  }
  // Strain noise of one point: the gradient of a 27-point fit, sigma_u voxel / (h sqrt(18)).
  const auto grad_sigma = [&](const std::vector<const P*>& ps) {
    double s2 = 0.0;
    for (const P* p : ps) s2 += p->sigma_u * p->sigma_u;
    const double sigma_u = ps.empty() ? 0.02 : std::sqrt(s2 / static_cast<double>(ps.size()));
    return sigma_u * f.voxel_mm[0] / (h * std::sqrt(18.0));
  };
  const std::size_t bins = f.z_edges_mm.size() - 1;
  std::vector<double> gamma(bins, NAN), gamma_sigma(bins, NAN);
  for (std::size_t b = 0; b < bins; ++b) {
    std::vector<const P*> in;
    for (const P& p : points) {
      if (p.z >= f.z_edges_mm[b] && p.z < f.z_edges_mm[b + 1]) in.push_back(&p);
    }
    if (in.size() < 4) continue;
    double g = 0.0, v = 0.0;
    for (const P* p : in) {
      g += p->gamma;
      v += p->vol;
    }
    g /= static_cast<double>(in.size());
    v /= static_cast<double>(in.size());
    const double independent = std::max(1.0, static_cast<double>(in.size()) / 9.0);
    const double sg = std::max(std::sqrt(2.0) * grad_sigma(in) / std::sqrt(independent), 1e-5);
    const double sv = std::max(std::sqrt(3.0) * grad_sigma(in) / std::sqrt(independent), 1e-5);
    const double centre = 0.5 * (f.z_edges_mm[b] + f.z_edges_mm[b + 1]);
    const std::string region = "z " + Mm(f.z_edges_mm[b]) + "-" + Mm(f.z_edges_mm[b + 1]) + " mm";
    out.push_back({"gamma_xz", region, increment, "", centre, g, sg});
    out.push_back({"volumetric", region, increment, "", centre, v, sv});
    gamma[b] = g;
    gamma_sigma[b] = sg;
  }
  // The band (dic::FindShearBand, the one definition validate uses too), where the peak stands out of
  // the bins' noise.
  double band_lo = f.z_edges_mm.front(), band_hi = f.z_edges_mm.back();
  const dic::ShearBand band = dic::FindShearBand(gamma, f.z_edges_mm, gamma_sigma);
  if (band.found) {
    band_lo = band.lo;
    band_hi = band.hi;
    const double width = f.z_edges_mm[band.peak_row + 1] - f.z_edges_mm[band.peak_row];
    out.push_back({"band_centre", "global", increment, "mm", band.centre, band.centre, 0.5 * width});
    out.push_back({"band_thickness", "global", increment, "mm", band.centre, band.thickness(), width});
  }
  // Near-wall versus centre (x displacement, voxels) and left-right asymmetry (volumetric strain), over
  // the band's heights.
  std::vector<const P*> wall, centre, left, right;
  const double yc = 0.5 * (f.y_mm[0] + f.y_mm[1]);
  const double third = (f.x_mm[1] - f.x_mm[0]) / 3.0;
  for (const P& p : points) {
    if (p.z < band_lo || p.z > band_hi) continue;
    if (p.y - f.y_mm[0] < f.wall_strip_mm || f.y_mm[1] - p.y < f.wall_strip_mm) wall.push_back(&p);
    if (std::abs(p.y - yc) < f.wall_strip_mm) centre.push_back(&p);
    if (p.x < f.x_mm[0] + third) left.push_back(&p);
    if (p.x > f.x_mm[1] - third) right.push_back(&p);
  }
  const auto mean = [](const std::vector<const P*>& ps, double P::*member) {
    double s = 0.0;
    for (const P* p : ps) s += p->*member;
    return s / static_cast<double>(ps.size());
  };
  const auto rms_u = [](const std::vector<const P*>& ps) {
    double s = 0.0;
    for (const P* p : ps) s += p->sigma_u * p->sigma_u;
    return std::sqrt(s / static_cast<double>(ps.size()));
  };
  if (wall.size() >= 4 && centre.size() >= 4) {
    const double sigma = std::max(
        std::sqrt(rms_u(wall) * rms_u(wall) / wall.size() + rms_u(centre) * rms_u(centre) / centre.size()),
        1e-3);
    out.push_back({"wall_contrast", "near walls", increment, "voxels", 0.0,
                   mean(wall, &P::ux) - mean(centre, &P::ux), sigma});
  }
  if (left.size() >= 4 && right.size() >= 4) {
    const double sl = std::sqrt(3.0) * grad_sigma(left) / std::sqrt(std::max(1.0, left.size() / 9.0));
    const double sr = std::sqrt(3.0) * grad_sigma(right) / std::sqrt(std::max(1.0, right.size() / 9.0));
    out.push_back({"asymmetry", "right - left", increment, "", 0.0,
                   mean(right, &P::vol) - mean(left, &P::vol), std::max(std::hypot(sl, sr), 1e-5)});
  }
  return out;
}

PlatenTilt MeasurePlatenTilt(const dic::Volume& scan, const FieldFrame& f) {
  const int64_t nx = scan.nx(), ny = scan.ny(), nz = scan.nz();
  const double vx = f.voxel_mm[0], vz = f.voxel_mm[2];
  // The columns over the shear area, a millimetre in from its walls (the platen's clearance to them
  // and the point spread).
  const auto index_range = [&](int axis, const std::array<double, 2>& mm, int64_t n) {
    const double a = (mm[0] + 1.0 - f.origin_mm[static_cast<std::size_t>(axis)]) /
                     f.voxel_mm[static_cast<std::size_t>(axis)];
    const double b = (mm[1] - 1.0 - f.origin_mm[static_cast<std::size_t>(axis)]) /
                     f.voxel_mm[static_cast<std::size_t>(axis)];
    return std::pair<int64_t, int64_t>{std::max<int64_t>(0, static_cast<int64_t>(std::ceil(a))),
                                       std::min<int64_t>(n - 1, static_cast<int64_t>(std::floor(b)))};
  };
  const auto [i0, i1] = index_range(0, f.x_mm, nx);
  const auto [j0, j1] = index_range(1, f.y_mm, ny);
  if (i1 - i0 < 9 || j1 < j0 || nz < 8) {
    throw ObservableError("the platen's tilt: the shear area spans too few voxels of the scan");
  }
  const int64_t columns = i1 - i0 + 1;
  // Each column's grey along z, averaged over y; and the voxels' scatter over y (to tell a solid plate
  // from the soil).
  std::vector<double> mean(static_cast<std::size_t>(columns * nz), 0.0), spread(mean.size(), 0.0);
  const double count = static_cast<double>(j1 - j0 + 1);
  for (int64_t k = 0; k < nz; ++k) {
    for (int64_t i = i0; i <= i1; ++i) {
      double s = 0.0, s2 = 0.0;
      for (int64_t j = j0; j <= j1; ++j) {
        const double g = scan(i, j, k);
        s += g;
        s2 += g * g;
      }
      const std::size_t at = static_cast<std::size_t>((i - i0) * nz + k);
      mean[at] = s / count;
      spread[at] = std::sqrt(std::max(0.0, s2 / count - mean[at] * mean[at]));
    }
  }
  const auto P = [&](int64_t c, int64_t k) { return mean[static_cast<std::size_t>(c * nz + k)]; };
  // Levels a few voxels either side of a face.
  const int64_t near = std::max<int64_t>(3, static_cast<int64_t>(std::lround(0.3 / vz)));
  const int64_t far = near + std::max<int64_t>(2, static_cast<int64_t>(std::lround(0.2 / vz)));
  std::vector<double> xs, zs;
  double plate_spread = 0.0, contrast = 0.0;
  for (int64_t c = 0; c < columns; ++c) {
    int64_t best = -1;
    double drop = 0.0;
    // A column's face: its strongest fall of grey going up (the floor's top, aluminium under the
    // soil, falls by far less). The air above may be a few voxels only (a small margin of the field
    // of view).
    for (int64_t k = far; k <= nz - 2 - near; ++k) {
      if (P(c, k) - P(c, k + 1) > drop) {
        drop = P(c, k) - P(c, k + 1);
        best = k;
      }
    }
    if (best < 0) continue;
    double below = 0.0, above = 0.0, scatter = 0.0;
    for (int64_t d = near; d <= far; ++d) {
      below += P(c, best - d);
      scatter += spread[static_cast<std::size_t>(c * nz + best - d)];
    }
    const int64_t top = std::min(far, nz - 2 - best);
    for (int64_t d = near; d <= top; ++d) above += P(c, best + 1 + d);
    const double n = static_cast<double>(far - near + 1);
    below /= n;
    above /= static_cast<double>(top - near + 1);
    if (below <= above) continue;
    // The face's height from the grey's area over the step (a plate below it, air above), which no
    // sampling phase biases, unlike a crossing's interpolation: sum_k (P_k - air) / (plate - air)
    // over the voxels k0..k1 about the step is the face's height above k0's lower edge.
    double filled = 0.0;
    for (int64_t k = best - near; k <= best + 1 + near; ++k) filled += (P(c, k) - above) / (below - above);
    const double z = f.origin_mm[2] + (static_cast<double>(best - near) - 0.5 + filled) * vz;
    xs.push_back(f.origin_mm[0] + static_cast<double>(i0 + c) * vx);
    zs.push_back(z);
    plate_spread += scatter / n;
    contrast += below - above;
  }
  if (xs.size() < 10) throw ObservableError("the platen's tilt: no edge of a platen over the shear area");
  plate_spread /= static_cast<double>(xs.size());
  contrast /= static_cast<double>(xs.size());
  // Under a solid plate the voxels of a row differ by the noise only; under the soil's surface by its
  // grains and pores.
  if (plate_spread > 0.25 * contrast) {
    throw ObservableError(
        "the platen's tilt: the strongest edge over the shear area is not a solid plate's (its "
        "voxels scatter by " +
        std::to_string(plate_spread / contrast) + " of its contrast)");
  }
  // The line, fitted again without the columns far off it.
  std::vector<uint8_t> keep(xs.size(), 1);
  PlatenTilt out;
  double slope = 0.0, middle = 0.0, sxx = 0.0, rss = 0.0;
  int used = 0;
  for (int pass = 0; pass < 2; ++pass) {
    double sx = 0.0, sz = 0.0;
    used = 0;
    for (std::size_t k = 0; k < xs.size(); ++k) {
      if (!keep[k]) continue;
      sx += xs[k];
      sz += zs[k];
      ++used;
    }
    if (used < 10) throw ObservableError("the platen's tilt: its face is not a plane over the shear area");
    const double mx = sx / used, mz = sz / used;
    double sxz = 0.0;
    sxx = 0.0;
    for (std::size_t k = 0; k < xs.size(); ++k) {
      if (!keep[k]) continue;
      sxx += (xs[k] - mx) * (xs[k] - mx);
      sxz += (xs[k] - mx) * (zs[k] - mz);
    }
    slope = sxz / sxx;
    middle = mz;
    std::vector<double> off;
    rss = 0.0;
    for (std::size_t k = 0; k < xs.size(); ++k) {
      const double r = zs[k] - mz - slope * (xs[k] - mx);
      if (keep[k]) {
        rss += r * r;
        off.push_back(std::abs(r));
      }
    }
    if (pass == 1) break;
    std::nth_element(off.begin(), off.begin() + static_cast<std::ptrdiff_t>(off.size() / 2), off.end());
    const double mad = 1.4826 * off[off.size() / 2];
    for (std::size_t k = 0; k < xs.size(); ++k) {
      keep[k] = std::abs(zs[k] - mz - slope * (xs[k] - mx)) <= 5.0 * mad + 1e-3 * vz;
    }
  }
  out.columns = used;
  out.rms_mm = std::sqrt(rss / used);
  if (out.rms_mm > vz) {
    throw ObservableError(
        "the platen's tilt: its face is not a plane over the shear area (its heights scatter by " +
        std::to_string(out.rms_mm / vz) + " voxels about a line)");
  }
  out.tilt_rad = std::atan(slope);
  const double span = xs.back() - xs.front();
  const double slope_sigma = std::max(2.0 * std::sqrt(rss / std::max(1, used - 2) / sxx), 0.01 * vz / span);
  out.sigma_rad = slope_sigma / (1.0 + slope * slope);
  out.height_mm = middle;
  return out;
}

Misfit CompareObservables(const std::vector<Observable>& recording,
                          const std::vector<Observable>& simulation) {
  std::map<std::string, const Observable*> sim;
  const auto key = [](const Observable& o) { return o.name + "|" + o.region + "|" + o.increment; };
  for (const Observable& o : simulation) sim[key(o)] = &o;
  Misfit m;
  std::size_t matched = 0;
  for (const Observable& o : recording) {
    const auto it = sim.find(key(o));
    if (it == sim.end()) {
      ++m.unmatched;
      continue;
    }
    ++matched;
    MisfitTerm t;
    t.recording = o;
    t.simulation = it->second->value;
    t.z = (t.simulation - o.value) / std::max(o.sigma, 1e-300);
    m.terms.push_back(t);
  }
  m.unmatched += static_cast<int64_t>(simulation.size() - matched);
  std::map<std::string, int> per_name;
  for (const MisfitTerm& t : m.terms) ++per_name[t.recording.name];
  for (MisfitTerm& t : m.terms) {
    t.weight = 1.0 / (static_cast<double>(per_name.size()) * per_name.at(t.recording.name));
    m.chi2 += t.weight * t.z * t.z;
  }
  return m;
}

std::vector<MisfitShare> RankMisfit(const Misfit& misfit) {
  // The recording's band per increment, to say where a profile's misfit is.
  std::map<std::string, std::pair<double, double>> band;  // increment -> centre, thickness
  for (const MisfitTerm& t : misfit.terms) {
    if (t.recording.name == "band_centre") band[t.recording.increment].first = t.recording.value;
    if (t.recording.name == "band_thickness") band[t.recording.increment].second = t.recording.value;
  }
  std::map<std::string, MisfitShare> groups;
  double total = 0.0;
  for (const MisfitTerm& t : misfit.terms) {
    std::string region = t.recording.region;
    if (t.recording.name == "gamma_xz" || t.recording.name == "volumetric" ||
        t.recording.name == "grain_rotation") {
      const auto b = band.find(t.recording.increment);
      if (b == band.end()) {
        region = "profile";
      } else if (t.recording.at < b->second.first - 0.5 * b->second.second) {
        region = "below the band";
      } else if (t.recording.at > b->second.first + 0.5 * b->second.second) {
        region = "above the band";
      } else {
        region = "band";
      }
    } else if (t.recording.name == "shear_stress" || t.recording.name == "vertical_displacement" ||
               t.recording.name == "pre_peak_stiffness") {
      region = "curve";
    } else if (t.recording.name == "pause_drop") {
      region = "pauses";
    }
    MisfitShare& g = groups[t.recording.name + "|" + region + "|" + t.recording.increment];
    g.name = t.recording.name;
    g.region = region;
    g.increment = t.recording.increment;
    g.share += t.weight * t.z * t.z;
    if (std::abs(t.z) > std::abs(g.worst_z)) g.worst_z = t.z;
    total += t.weight * t.z * t.z;
  }
  std::vector<MisfitShare> out;
  for (auto& [k, g] : groups) {
    (void)k;
    g.share = total > 0.0 ? g.share / total : 0.0;
    out.push_back(g);
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const MisfitShare& a, const MisfitShare& b) { return a.share > b.share; });
  return out;
}

}  // namespace dem
