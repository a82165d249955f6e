#include "dic/plot.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>

namespace dic::fig {
namespace {

constexpr Rgb kGridLine{232, 232, 232};
constexpr double kBandOpacity = 0.22;
constexpr double kMarkerPt = 1.6;
constexpr double kPad = 4.0;  // space between a frame and what is drawn about it

// Colour maps as anchor colours, interpolated linearly.
const std::vector<Rgb> kViridis = {{68, 1, 84},    {72, 40, 120},  {62, 73, 137},  {49, 104, 142},
                                   {38, 130, 142}, {31, 158, 137}, {53, 183, 121}, {110, 206, 88},
                                   {181, 222, 43}, {253, 231, 37}};
// ColorBrewer RdBu reversed: blue for negative (compaction), red for positive (dilation).
const std::vector<Rgb> kBlueRed = {{5, 48, 97},     {33, 102, 172},  {67, 147, 195},  {146, 197, 222},
                                   {209, 229, 240}, {247, 247, 247}, {253, 219, 199}, {244, 165, 130},
                                   {214, 96, 77},   {178, 24, 43},   {103, 0, 31}};

Rgb Interpolate(const std::vector<Rgb>& map, double t) {
  t = std::clamp(t, 0.0, 1.0) * static_cast<double>(map.size() - 1);
  const auto i = std::min(static_cast<std::size_t>(t), map.size() - 2);
  const double f = t - static_cast<double>(i);
  const auto mix = [f](uint8_t a, uint8_t b) {
    return static_cast<uint8_t>(std::lround((1 - f) * a + f * b));
  };
  return {mix(map[i].r, map[i + 1].r), mix(map[i].g, map[i + 1].g), mix(map[i].b, map[i + 1].b)};
}

// Extends [lo, hi] to hold v.
void Hold(double v, double* lo, double* hi) {
  if (!std::isfinite(v)) return;
  *lo = std::min(*lo, v);
  *hi = std::max(*hi, v);
}

// A data range with a margin of `margin` of its span each side; a single value gets a span of its own.
Interval WithMargin(double lo, double hi, double margin) {
  if (!std::isfinite(lo) || !std::isfinite(hi)) return {0.0, 1.0};
  if (!(hi > lo)) {
    const double half = std::abs(lo) > 0 ? 0.1 * std::abs(lo) : 0.5;
    return {lo - half, hi + half};
  }
  const double pad = margin * (hi - lo);
  return {lo - pad, hi + pad};
}

std::vector<Pt> Circle(Pt c, double r) {
  std::vector<Pt> out;
  for (int k = 0; k < 12; ++k) {
    const double a = 2.0 * M_PI * k / 12.0;
    out.push_back({c.x + r * std::cos(a), c.y + r * std::sin(a)});
  }
  return out;
}

// Whether the segment a-b passes through `box` (Liang-Barsky).
bool Crosses(Pt a, Pt b, const Box& box) {
  double t0 = 0.0, t1 = 1.0;
  const double dx = b.x - a.x, dy = b.y - a.y;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {a.x - box.x0, box.x1 - a.x, a.y - box.y0, box.y1 - a.y};
  for (int k = 0; k < 4; ++k) {
    if (p[k] == 0.0) {
      if (q[k] < 0.0) return false;
      continue;
    }
    const double t = q[k] / p[k];
    if (p[k] < 0.0) {
      t0 = std::max(t0, t);
    } else {
      t1 = std::min(t1, t);
    }
    if (t0 > t1) return false;
  }
  return true;
}

bool Inside(Pt p, const std::vector<Pt>& polygon) {
  bool in = false;
  for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    const Pt a = polygon[i], b = polygon[j];
    if ((a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x) in = !in;
  }
  return in;
}

// What a legend must not cover: the lines, bars and markers drawn, and the bands' areas.
struct Occupied {
  std::vector<std::pair<Pt, Pt>> segments;
  std::vector<std::vector<Pt>> areas;

  bool Covers(const Box& box) const {
    for (const auto& [a, b] : segments) {
      if (Crosses(a, b, box)) return true;
    }
    const Pt corners[4] = {{box.x0, box.y0}, {box.x1, box.y0}, {box.x0, box.y1}, {box.x1, box.y1}};
    for (const auto& area : areas) {
      for (const Pt& c : corners) {
        if (Inside(c, area)) return true;
      }
      for (std::size_t k = 0; k < area.size(); ++k) {
        if (Crosses(area[k], area[(k + 1) % area.size()], box)) return true;
      }
    }
    return false;
  }
};

// Legend geometry: a sample of the line and the label, a row per entry.
constexpr double kLegendSample = 16.0;
constexpr double kLegendRow = 1.35 * kTickPt;

std::vector<const Series*> Entries(const std::vector<Series>& series) {
  std::vector<const Series*> out;
  for (const Series& s : series) {
    if (!s.label.empty()) out.push_back(&s);
  }
  return out;
}

double EntryWidth(const Series& s) { return kLegendSample + 4.0 + TextWidth(s.label, kTickPt); }

void DrawEntry(Canvas& c, const Series& s, Pt at) {
  // `at`: the left end of the sample, on the label's middle line.
  if (s.spread == Series::Spread::kBand) {
    c.FillBox({at.x, at.y - 2.5, at.x + kLegendSample, at.y + 2.5}, s.colour, kBandOpacity);
  }
  if (s.spread == Series::Spread::kBars) {
    c.Line({{at.x + 0.5 * kLegendSample, at.y - 3.0}, {at.x + 0.5 * kLegendSample, at.y + 3.0}}, s.colour,
           0.6);
  }
  if (s.line) c.Line({at, {at.x + kLegendSample, at.y}}, s.colour, s.width_pt, s.dashed);
  if (s.markers) c.Fill(Circle({at.x + 0.5 * kLegendSample, at.y}, kMarkerPt), s.colour);
  c.Text(s.label, {at.x + kLegendSample + 4.0, at.y + 0.5 * CapHeight(kTickPt)}, kTickPt);
}

}  // namespace

Rgb SeriesColour(int index) {
  static const Rgb colours[] = {{0, 114, 178}, {213, 94, 0},   {0, 158, 115},  {204, 121, 167},
                                {230, 159, 0}, {86, 180, 233}, {240, 228, 66}, {0, 0, 0}};
  return colours[static_cast<std::size_t>(index) % 8];
}

double NiceStep(double span, int count) {
  const double raw = span / std::max(count, 1);
  if (!(raw > 0) || !std::isfinite(raw)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= raw * (1 - 1e-9)) return m * p;
  }
  return 10.0 * p;
}

namespace {

// The multiples of `step` within [lo, hi].
std::vector<double> Ticks(double lo, double hi, double step) {
  std::vector<double> out;
  for (double t = std::ceil(lo / step - 1e-9) * step; t <= hi + 1e-9 * step; t += step) out.push_back(t);
  return out;
}

// A tick step for [lo, hi]: NiceStep's, made finer (5, 2, 1, 0.5, ...) until at least three ticks
// fall inside the range.
double AxisStep(double lo, double hi, int count) {
  double step = NiceStep(hi - lo, count);
  for (int k = 0; k < 6 && Ticks(lo, hi, step).size() < 3; ++k) {
    const double mantissa = step / std::pow(10.0, std::floor(std::log10(step) + 1e-9));
    step *= mantissa < 3 ? 0.5 : 0.4;  // 1 -> 0.5, 2 -> 1, 5 -> 2
  }
  return step;
}

}  // namespace

std::vector<std::string> Wrap(const std::string& text, double width_pt, double size_pt) {
  std::vector<std::string> lines;
  std::string line;
  std::size_t at = 0;
  while (at <= text.size()) {
    const std::size_t space = std::min(text.find(' ', at), text.size());
    const std::string word = text.substr(at, space - at);
    const std::string longer = line.empty() ? word : line + " " + word;
    if (!line.empty() && TextWidth(longer, size_pt) > width_pt) {
      lines.push_back(line);
      line = word;
    } else {
      line = longer;
    }
    at = space + 1;
  }
  if (!line.empty()) lines.push_back(line);
  return lines;
}

std::string TickLabel(double value, double step) {
  if (std::abs(value) < 1e-9 * std::max(step, 1e-300)) value = 0.0;
  char b[32];
  const double magnitude = std::max(std::abs(value), step);
  if (magnitude >= 1e5 || step < 1e-4) {
    std::snprintf(b, sizeof b, "%.3g", value);
  } else {
    const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
    std::snprintf(b, sizeof b, "%.*f", decimals, value);
  }
  return b;
}

namespace {

void XAxis(Canvas& c, const Box& f, Interval x, const std::string& label, bool grid) {
  const auto px = [&](double v) { return f.x0 + (v - x.lo) / (x.hi - x.lo) * f.width(); };
  const double xs = AxisStep(x.lo, x.hi, std::max(3, static_cast<int>(f.width() / 36.0)));
  for (const double t : Ticks(x.lo, x.hi, xs)) {
    if (grid) c.Line({{px(t), f.y0}, {px(t), f.y1}}, kGridLine, 0.4);
    c.Line({{px(t), f.y1}, {px(t), f.y1 + 2.5}}, kBlack, 0.5);
    c.Text(TickLabel(t, xs), {px(t), f.y1 + 3.5 + CapHeight(kTickPt)}, kTickPt, Align::kCentre);
  }
  c.Text(label, {0.5 * (f.x0 + f.x1), f.y1 + 6.0 + CapHeight(kTickPt) + CapHeight(kLabelPt) + 2.0}, kLabelPt,
         Align::kCentre);
}

void YAxis(Canvas& c, const Box& f, Interval y, const std::string& label, bool grid) {
  const auto py = [&](double v) { return f.y1 - (v - y.lo) / (y.hi - y.lo) * f.height(); };
  const double ys = AxisStep(y.lo, y.hi, std::max(3, static_cast<int>(f.height() / 28.0)));
  double widest = 0.0;
  for (const double t : Ticks(y.lo, y.hi, ys)) {
    if (grid) c.Line({{f.x0, py(t)}, {f.x1, py(t)}}, kGridLine, 0.4);
    c.Line({{f.x0 - 2.5, py(t)}, {f.x0, py(t)}}, kBlack, 0.5);
    const std::string text = TickLabel(t, ys);
    widest = std::max(widest, TextWidth(text, kTickPt));
    c.Text(text, {f.x0 - 3.5, py(t) + 0.5 * CapHeight(kTickPt)}, kTickPt, Align::kRight);
  }
  c.Text(label, {f.x0 - 5.5 - widest - 2.5, 0.5 * (f.y0 + f.y1)}, kLabelPt, Align::kCentre, kBlack, true);
}

// The widest tick label YAxis would draw on a frame `height` tall.
double YTickWidth(Interval y, double height) {
  const double ys = AxisStep(y.lo, y.hi, std::max(3, static_cast<int>(height / 28.0)));
  double widest = 0.0;
  for (const double t : Ticks(y.lo, y.hi, ys)) {
    widest = std::max(widest, TextWidth(TickLabel(t, ys), kTickPt));
  }
  return widest;
}

}  // namespace

void DrawAxes(Canvas& c, const Box& f, Interval x, Interval y, const std::string& x_label,
              const std::string& y_label, bool grid) {
  XAxis(c, f, x, x_label, grid);
  YAxis(c, f, y, y_label, grid);
}

namespace {

// Data values to the frame's points, values outside the range held at its edge.
struct Mapping {
  Box f;
  Interval x, y;
  double X(double v) const { return f.x0 + (std::clamp(v, x.lo, x.hi) - x.lo) / (x.hi - x.lo) * f.width(); }
  double Y(double v) const { return f.y1 - (std::clamp(v, y.lo, y.hi) - y.lo) / (y.hi - y.lo) * f.height(); }
  Pt operator()(double vx, double vy) const { return {X(vx), Y(vy)}; }
};

double HalfAt(const Series& s, std::size_t k) {
  return s.spread != Series::Spread::kNone && k < s.spread_half.size() ? s.spread_half[k] : NAN;
}

// The ends of a point's spread, along x or y.
std::pair<Pt, Pt> SpreadEnds(const Series& s, std::size_t k, double half, const Mapping& m) {
  if (s.spread_along_x) return {m(s.x[k] - half, s.y[k]), m(s.x[k] + half, s.y[k])};
  return {m(s.x[k], s.y[k] - half), m(s.x[k], s.y[k] + half)};
}

// The range of every point, band and bar drawn, and the marks, with a margin.
void FitRange(const std::vector<Series>& series, const AxesSpec& spec, Interval* x, Interval* y) {
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const Series& s : series) {
    for (std::size_t k = 0; k < s.x.size() && k < s.y.size(); ++k) {
      if (!std::isfinite(s.x[k]) || !std::isfinite(s.y[k])) continue;
      const double half = std::isfinite(HalfAt(s, k)) ? HalfAt(s, k) : 0.0;
      const double hx = s.spread_along_x ? half : 0.0, hy = s.spread_along_x ? 0.0 : half;
      Hold(s.x[k] - hx, &x0, &x1);
      Hold(s.x[k] + hx, &x0, &x1);
      Hold(s.y[k] - hy, &y0, &y1);
      Hold(s.y[k] + hy, &y0, &y1);
    }
  }
  for (const Mark& m : spec.x_marks) Hold(m.at, &x0, &x1);
  for (const Mark& m : spec.y_marks) Hold(m.at, &y0, &y1);
  *x = spec.x_range ? *spec.x_range : WithMargin(x0, x1, 0.05);
  *y = spec.y_range ? *spec.y_range : WithMargin(y0, y1, 0.05);
}

// Calls `band(polygon)` for each run of points with a known spread (kBand), `bar(lo, hi)` for each
// bar (kBars), and `segment(a, b)` for each piece of line and each point (a == b).
template <class Band, class Bar, class Segment>
void Trace(const Series& s, const Mapping& m, Band band, Bar bar, Segment segment) {
  std::vector<Pt> upper, lower;
  const auto close_band = [&] {
    if (upper.size() > 1) {
      std::vector<Pt> area = upper;
      area.insert(area.end(), lower.rbegin(), lower.rend());
      band(area);
    }
    upper.clear();
    lower.clear();
  };
  Pt last{};
  bool have = false;
  for (std::size_t k = 0; k < s.x.size() && k < s.y.size(); ++k) {
    if (!std::isfinite(s.x[k]) || !std::isfinite(s.y[k])) {
      have = false;
      close_band();
      continue;
    }
    const Pt p = m(s.x[k], s.y[k]);
    if (have && s.line) segment(last, p);
    segment(p, p);
    const double half = HalfAt(s, k);
    if (std::isfinite(half)) {
      const auto [lo, hi] = SpreadEnds(s, k, half, m);
      if (s.spread == Series::Spread::kBars) bar(lo, hi);
      if (s.spread == Series::Spread::kBand) {
        upper.push_back(hi);
        lower.push_back(lo);
      }
    } else {
      close_band();
    }
    last = p;
    have = true;
  }
  close_band();
}

Occupied OccupiedBy(const std::vector<Series>& series, const Mapping& m) {
  Occupied o;
  for (const Series& s : series) {
    const auto segment = [&](Pt a, Pt b) { o.segments.push_back({a, b}); };
    Trace(
        s, m, [&](const std::vector<Pt>& area) { o.areas.push_back(area); }, segment, segment);
  }
  return o;
}

// The legend's box: the first place inside the frame where it covers nothing drawn (the corners,
// then the middles of the sides), else rows above the frame, which then starts lower.
Box PlaceLegend(const std::vector<const Series*>& entries, const std::vector<Series>& series, Mapping* m,
                bool* outside) {
  *outside = false;
  if (entries.empty()) return {};
  double w = 0.0;
  for (const Series* s : entries) w = std::max(w, EntryWidth(*s));
  w += 2 * 3.0;
  const double h = entries.size() * kLegendRow + 2 * 2.0;
  const Box& f = m->f;
  const Occupied o = OccupiedBy(series, *m);
  const double inset = 3.0;
  const double left = f.x0 + inset, right = f.x1 - inset - w, centre = 0.5 * (f.x0 + f.x1 - w);
  const double top = f.y0 + inset, bottom = f.y1 - inset - h, middle = 0.5 * (f.y0 + f.y1 - h);
  for (const Pt at : {Pt{right, top}, Pt{left, top}, Pt{right, bottom}, Pt{left, bottom}, Pt{centre, top},
                      Pt{centre, bottom}, Pt{right, middle}, Pt{left, middle}}) {
    const Box b{at.x, at.y, at.x + w, at.y + h};
    if (b.x0 >= f.x0 && b.x1 <= f.x1 && b.y0 >= f.y0 && b.y1 <= f.y1 && !o.Covers(b)) return b;
  }
  *outside = true;
  int rows = 1;
  double along = 0.0;
  for (const Series* s : entries) {
    const double entry = EntryWidth(*s) + 8.0;
    if (along > 0.0 && along + entry > f.width()) {
      ++rows;
      along = 0.0;
    }
    along += entry;
  }
  const Box b{f.x0, f.y0, f.x1, f.y0 + rows * kLegendRow + 2.0};
  m->f.y0 += b.height() + 2.0;
  return b;
}

// The title's and the subtitle's lines from the top left; returns where they end.
double DrawHeading(Canvas& c, const std::vector<std::string>& title,
                   const std::vector<std::string>& subtitle) {
  double y = 6.0;
  for (const std::string& line : title) {
    c.Text(line, {6.0, y + CapHeight(kTitlePt)}, kTitlePt);
    y += kTitlePt + 1.5;
  }
  for (const std::string& line : subtitle) {
    c.Text(line, {6.0, y + CapHeight(kNotePt)}, kNotePt, Align::kLeft, {70, 70, 70});
    y += kNotePt + 1.5;
  }
  return y;
}

void DrawLegend(Canvas& c, const std::vector<const Series*>& entries, const Box& b, bool outside) {
  if (!outside) {
    c.FillBox(b, kWhite, 0.85);
    c.Frame(b, {200, 200, 200}, 0.4);
    for (std::size_t k = 0; k < entries.size(); ++k) {
      DrawEntry(c, *entries[k], {b.x0 + 3.0, b.y0 + 2.0 + (k + 0.5) * kLegendRow});
    }
    return;
  }
  double along = 0.0, row = 0.0;
  for (const Series* s : entries) {
    const double entry = EntryWidth(*s) + 8.0;
    if (along > 0.0 && along + entry > b.width()) {
      row += 1.0;
      along = 0.0;
    }
    DrawEntry(c, *s, {b.x0 + along, b.y0 + 1.0 + (row + 0.5) * kLegendRow});
    along += entry;
  }
}

// The shaded stripes, the axes, the zero lines and the marks.
void DrawBackground(Canvas& c, const AxesSpec& spec, const Mapping& m) {
  constexpr Rgb kShade{222, 235, 247};
  const Box& f = m.f;
  for (const Interval& b : spec.x_shades) c.FillBox({m.X(b.lo), f.y0, m.X(b.hi), f.y1}, kShade);
  for (const Interval& b : spec.y_shades) c.FillBox({f.x0, m.Y(b.hi), f.x1, m.Y(b.lo)}, kShade);
  DrawAxes(c, f, m.x, m.y, spec.x_label, spec.y_label, true);
  if (m.y.lo < 0 && m.y.hi > 0) c.Line({{f.x0, m.Y(0)}, {f.x1, m.Y(0)}}, kGrey, 0.5);
  if (m.x.lo < 0 && m.x.hi > 0 && !spec.x_marks.empty()) c.Line({{m.X(0), f.y0}, {m.X(0), f.y1}}, kGrey, 0.5);
  for (const Mark& k : spec.x_marks) {
    c.Line({{m.X(k.at), f.y0}, {m.X(k.at), f.y1}}, kGrey, 0.5, true);
    c.Text(k.label, {m.X(k.at) + 2.0, f.y0 + 2.0 + CapHeight(kNotePt)}, kNotePt, Align::kLeft, kGrey);
  }
  for (const Mark& k : spec.y_marks) {
    c.Line({{f.x0, m.Y(k.at)}, {f.x1, m.Y(k.at)}}, kGrey, 0.5, true);
    c.Text(k.label, {f.x0 + 3.0, m.Y(k.at) - 2.0}, kNotePt, Align::kLeft, kGrey);
  }
}

// Bands first, then bars and lines, then markers, so that no band hides a line.
void DrawSeries(Canvas& c, const std::vector<Series>& series, const Mapping& m, PlotLayout* layout) {
  for (const Series& s : series) {
    if (s.spread == Series::Spread::kNone) continue;
    bool banded = false, barred = false;
    Trace(
        s, m,
        [&](const std::vector<Pt>& area) {
          c.Fill(area, s.colour, kBandOpacity);
          layout->drawn.insert(layout->drawn.end(), area.begin(), area.end());
          banded = true;
        },
        [&](Pt lo, Pt hi) {
          const double cap = 1.8;
          c.Line({lo, hi}, s.colour, 0.6);
          const Pt across = s.spread_along_x ? Pt{0.0, cap} : Pt{cap, 0.0};
          for (const Pt& end : {lo, hi}) {
            c.Line({{end.x - across.x, end.y - across.y}, {end.x + across.x, end.y + across.y}}, s.colour,
                   0.6);
          }
          layout->drawn.push_back(lo);
          layout->drawn.push_back(hi);
          barred = true;
        },
        [](Pt, Pt) {});
    layout->bands += banded ? 1 : 0;
    layout->bars += barred ? 1 : 0;
  }
  for (const Series& s : series) {
    std::vector<Pt> run;
    const auto flush = [&] {
      if (s.line && run.size() > 1) c.Line(run, s.colour, s.width_pt, s.dashed);
      run.clear();
    };
    for (std::size_t k = 0; k < s.x.size() && k < s.y.size(); ++k) {
      if (!std::isfinite(s.x[k]) || !std::isfinite(s.y[k])) {
        flush();
        continue;
      }
      run.push_back(m(s.x[k], s.y[k]));
      layout->drawn.push_back(run.back());
      if (s.markers) c.Fill(Circle(run.back(), kMarkerPt), s.colour);
    }
    flush();
  }
}

}  // namespace

Canvas LinePlot(const std::vector<Series>& series, const AxesSpec& spec, PlotLayout* layout_out) {
  Mapping m;
  FitRange(series, spec, &m.x, &m.y);
  // The frame: room for the title, the tick labels (over every height the frame may take: a legend
  // above it shortens it), the axis labels and the note.
  double widest = 0.0;
  for (double h = 0.3 * spec.height_pt; h <= spec.height_pt; h += 10.0)
    widest = std::max(widest, YTickWidth(m.y, h));
  const std::vector<std::string> title = Wrap(spec.title, spec.width_pt - 12.0, kTitlePt);
  const std::vector<std::string> note = Wrap(spec.note, spec.width_pt - 12.0, kNotePt);
  m.f.x0 = 5.5 + widest + 2.5 + kLabelPt + 2.0;
  m.f.x1 = spec.width_pt - 10.0;
  m.f.y0 = 6.0 + title.size() * (kTitlePt + 1.5) + (title.empty() ? 0.0 : 2.5);
  m.f.y1 = spec.height_pt - (6.0 + CapHeight(kTickPt) + CapHeight(kLabelPt) + 2.0 + 5.0) -
           (note.empty() ? 0.0 : note.size() * (kNotePt + 1.5) + 2.0);

  PlotLayout layout;
  const std::vector<const Series*> entries = Entries(series);
  layout.legend = PlaceLegend(entries, series, &m, &layout.legend_outside);
  Canvas c(spec.width_pt, spec.height_pt);
  DrawBackground(c, spec, m);
  DrawSeries(c, series, m, &layout);
  c.Frame(m.f);
  if (!entries.empty()) DrawLegend(c, entries, layout.legend, layout.legend_outside);
  DrawHeading(c, title, {});
  for (std::size_t k = 0; k < note.size(); ++k) {
    c.Text(note[k], {6.0, spec.height_pt - 4.0 - (note.size() - 1 - k) * (kNotePt + 1.5)}, kNotePt,
           Align::kLeft, {90, 90, 90});
  }
  layout.frame = m.f;
  layout.x = m.x;
  layout.y = m.y;
  if (layout_out) *layout_out = layout;
  return c;
}

PlotLayout Shifted(PlotLayout l, Pt by) {
  const auto move = [&](Box& b) { b = {b.x0 + by.x, b.y0 + by.y, b.x1 + by.x, b.y1 + by.y}; };
  move(l.frame);
  move(l.legend);
  for (Pt& p : l.drawn) p = {p.x + by.x, p.y + by.y};
  return l;
}

namespace {

const std::vector<Rgb>& PaletteOf(const ColourScale& scale) { return scale.diverging ? kBlueRed : kViridis; }

// The scale's colours from its low end to its high end, in the steps a colour bar draws.
std::vector<Rgb> Gradient(const ColourScale& scale) {
  constexpr int kSteps = 128;
  std::vector<Rgb> cells(kSteps);
  for (int k = 0; k < kSteps; ++k) {
    cells[static_cast<std::size_t>(k)] =
        Interpolate(PaletteOf(scale), (k + 0.5) / static_cast<double>(kSteps));
  }
  return cells;
}

}  // namespace

Rgb ColourOf(const ColourScale& scale, double value) {
  if (!std::isfinite(value)) return kNoData;
  return Interpolate(PaletteOf(scale), (value - scale.lo) / (scale.hi - scale.lo));
}

void ColourBar(Canvas& c, const Box& bar, const ColourScale& scale, bool no_data_key) {
  std::vector<Rgb> cells = Gradient(scale);
  std::reverse(cells.begin(), cells.end());  // the top cell first: high values up
  const int steps = static_cast<int>(cells.size());
  c.Cells(bar, 1, steps, std::move(cells));
  c.Frame(bar, kBlack, 0.5);
  const double step = AxisStep(scale.lo, scale.hi, std::max(3, static_cast<int>(bar.height() / 28.0)));
  for (const double t : Ticks(scale.lo, scale.hi, step)) {
    const double y = bar.y1 - (t - scale.lo) / (scale.hi - scale.lo) * bar.height();
    c.Line({{bar.x1, y}, {bar.x1 + 2.5, y}}, kBlack, 0.5);
    c.Text(TickLabel(t, step), {bar.x1 + 4.0, y + 0.5 * CapHeight(kTickPt)}, kTickPt);
  }
  c.Text(scale.unit, {bar.x0, bar.y0 - 4.0}, kTickPt);
  if (no_data_key) {
    const Box key{bar.x0, bar.y1 + 5.0, bar.x1, bar.y1 + 5.0 + 0.6 * bar.width()};
    c.FillBox(key, kNoData);
    c.Text("no data", {key.x1 + 4.0, key.y1}, kTickPt);
  }
}

void ColourBarAcross(Canvas& c, const Box& bar, const ColourScale& scale) {
  std::vector<Rgb> cells = Gradient(scale);
  const int steps = static_cast<int>(cells.size());
  c.Cells(bar, steps, 1, std::move(cells));
  c.Frame(bar, kBlack, 0.5);
  const double step = AxisStep(scale.lo, scale.hi, std::max(2, static_cast<int>(bar.width() / 30.0)));
  for (const double t : Ticks(scale.lo, scale.hi, step)) {
    const double x = bar.x0 + (t - scale.lo) / (scale.hi - scale.lo) * bar.width();
    c.Line({{x, bar.y1}, {x, bar.y1 + 2.5}}, kBlack, 0.5);
    c.Text(TickLabel(t, step), {x, bar.y1 + 3.5 + CapHeight(kTickPt)}, kTickPt, Align::kCentre);
  }
  c.Text(scale.unit, {bar.x1 + 4.0, bar.y1}, kTickPt);
}

void ScaleBar(Canvas& c, Pt at, double pt_per_mm, double span_mm) {
  const double length_mm = NiceStep(span_mm / 5.0, 1);
  const double length = length_mm * pt_per_mm;
  c.Line({at, {at.x + length, at.y}}, kBlack, 1.5);
  c.Line({{at.x, at.y - 2.5}, {at.x, at.y + 2.5}}, kBlack, 0.5);
  c.Line({{at.x + length, at.y - 2.5}, {at.x + length, at.y + 2.5}}, kBlack, 0.5);
  c.Text(TickLabel(length_mm, length_mm) + " mm", {at.x + length + 4.0, at.y + 0.5 * CapHeight(kTickPt)},
         kTickPt);
}

Canvas ScalarMap(const MapSpec& spec, MapLayout* layout_out) {
  const double span_x = std::max(spec.x_mm.hi - spec.x_mm.lo, 1e-9),
               span_y = std::max(spec.y_mm.hi - spec.y_mm.lo, 1e-9);
  double widest = 0.0;
  for (double h = 20.0; h <= spec.max_height_pt; h += 10.0)
    widest = std::max(widest, YTickWidth(spec.y_mm, h));
  const double left = 5.5 + widest + 2.5 + kLabelPt + 4.0;
  const double colour_w = 9.0;
  double bar_labels = 0.0;
  for (double h = 20.0; h <= spec.max_height_pt; h += 10.0)
    bar_labels = std::max(bar_labels, YTickWidth({spec.scale.lo, spec.scale.hi}, h));
  bar_labels = std::max(bar_labels, TextWidth("no data", kTickPt));
  const double right = spec.colour_bar ? 10.0 + colour_w + 4.0 + bar_labels + 4.0 : 8.0;
  const std::vector<std::string> title = Wrap(spec.title, spec.width_pt - 12.0, kTitlePt);
  const std::vector<std::string> subtitle = Wrap(spec.subtitle, spec.width_pt - 12.0, kNotePt);
  double top = 6.0 + title.size() * (kTitlePt + 1.5) + subtitle.size() * (kNotePt + 1.5);
  if (!title.empty() || !subtitle.empty()) top += 3.0;
  if (spec.colour_bar) top += kTickPt + 4.0;  // the colour bar's unit
  double frame_w = spec.width_pt - left - right;
  double frame_h = frame_w * span_y / span_x;
  if (frame_h > spec.max_height_pt) {
    frame_h = spec.max_height_pt;
    frame_w = frame_h * span_x / span_y;
  }
  MapLayout layout;
  layout.frame = {left, top, left + frame_w, top + frame_h};
  layout.x = spec.x_mm;
  layout.y = spec.y_mm;
  const Box& f = layout.frame;
  const double below = 6.0 + CapHeight(kTickPt) + CapHeight(kLabelPt) + 2.0 + 4.0;
  layout.bottom = f.y1 + below + (spec.scale_bar ? 12.0 : 0.0);
  Canvas c(spec.width_pt, layout.bottom + 4.0);

  std::vector<Rgb> cells(static_cast<std::size_t>(spec.cols) * static_cast<std::size_t>(spec.rows));
  for (int r = 0; r < spec.rows; ++r) {
    for (int k = 0; k < spec.cols; ++k) {
      // The canvas's row 0 is at the top; the map's at the bottom.
      cells[static_cast<std::size_t>(k + spec.cols * (spec.rows - 1 - r))] =
          ColourOf(spec.scale, spec.values[static_cast<std::size_t>(k + spec.cols * r)]);
    }
  }
  c.Cells(f, spec.cols, spec.rows, std::move(cells));
  DrawAxes(c, f, spec.x_mm, spec.y_mm, spec.x_label, spec.y_label, false);
  c.Frame(f);
  for (const Mark& m : spec.y_marks) {
    const double y = MapPoint(layout, spec.x_mm.lo, m.at).y;
    c.Line({{f.x0, y}, {f.x1, y}}, kBlack, 0.6, true);
    if (m.label.empty()) continue;
    const Box b = TextBox(m.label, {f.x0 + 3.0, y - 2.0}, kNotePt, Align::kLeft);
    c.FillBox({b.x0 - 1.0, b.y0 - 1.0, b.x1 + 1.0, b.y1}, kWhite, 0.8);  // legible over any colour
    c.Text(m.label, {f.x0 + 3.0, y - 2.0}, kNotePt);
  }
  layout.scale = spec.scale;
  if (spec.colour_bar) {
    layout.colour_bar = {f.x1 + 10.0, f.y0, f.x1 + 10.0 + colour_w, f.y1};
    ColourBar(c, layout.colour_bar, spec.scale, spec.no_data_key);
  }
  if (spec.scale_bar) ScaleBar(c, {f.x0, f.y1 + below + 4.0}, frame_w / span_x, span_x);
  DrawHeading(c, title, subtitle);
  if (layout_out) *layout_out = layout;
  return c;
}

Pt MapPoint(const MapLayout& l, double x_mm, double y_mm) {
  return {l.frame.x0 + (x_mm - l.x.lo) / (l.x.hi - l.x.lo) * l.frame.width(),
          l.frame.y1 - (y_mm - l.y.lo) / (l.y.hi - l.y.lo) * l.frame.height()};
}

Canvas BarChart(const std::vector<BarRow>& rows, const BarSpec& spec) {
  const std::size_t values = spec.colours.empty() ? 1 : spec.colours.size();
  const double bar_h = 5.0, row_h = values * bar_h + 4.0;
  double label_w = 0.0;
  for (const BarRow& r : rows) label_w = std::max(label_w, TextWidth(r.label, kTickPt));
  label_w = std::min(label_w, 0.45 * spec.width_pt);
  double note_w = 0.0;
  for (const BarRow& r : rows) note_w = std::max(note_w, TextWidth(r.note, kNotePt));
  double largest = spec.reference ? spec.reference->at : 0.0;
  for (const BarRow& r : rows) {
    for (double v : r.values) {
      if (std::isfinite(v)) largest = std::max(largest, v);
    }
  }
  if (!(largest > 0)) largest = 1.0;
  const std::vector<std::string> title = Wrap(spec.title, spec.width_pt - 12.0, kTitlePt);
  const std::vector<std::string> subtitle = Wrap(spec.subtitle, spec.width_pt - 12.0, kNotePt);
  double top = 6.0 + title.size() * (kTitlePt + 1.5) + subtitle.size() * (kNotePt + 1.5) + 3.0;
  if (!spec.series.empty()) top += kLegendRow + 2.0;
  if (spec.reference) top += kNotePt + 2.0;
  Box f{6.0 + label_w + 6.0, top, spec.width_pt - 8.0 - note_w - 6.0, top + row_h * rows.size() + 2.0};
  const Interval x{0.0, 1.03 * largest};
  const double bottom = f.y1 + 6.0 + CapHeight(kTickPt) + CapHeight(kLabelPt) + 2.0 + 6.0;
  Canvas c(spec.width_pt, bottom);
  const auto px = [&](double v) { return f.x0 + std::clamp(v, 0.0, x.hi) / x.hi * f.width(); };
  XAxis(c, f, {0.0, x.hi}, spec.value_label, false);
  if (rows.empty())
    c.Text("(nothing to show)", {0.5 * (f.x0 + f.x1), f.y0 - 2.0}, kNotePt, Align::kCentre, kGrey);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const BarRow& r = rows[k];
    const double y = f.y0 + 2.0 + row_h * k;
    std::string label = r.label;
    while (label.size() > 4 && TextWidth(label, kTickPt) > label_w)
      label = label.substr(0, label.size() - 4) + "...";
    c.Text(label, {f.x0 - 6.0, y + 0.5 * row_h + 0.5 * CapHeight(kTickPt) - 1.0}, kTickPt, Align::kRight);
    double end = f.x0;
    for (std::size_t j = 0; j < r.values.size() && j < values; ++j) {
      const double w = px(r.values[j]);
      const Rgb colour = spec.colours.empty() ? SeriesColour(0) : spec.colours[j];
      c.FillBox({f.x0, y + j * bar_h + 1.0, std::max(w, f.x0 + 0.5), y + (j + 1) * bar_h + 0.5}, colour);
      end = std::max(end, w);
    }
    c.Text(r.note, {end + 3.0, y + 0.5 * row_h + 0.5 * CapHeight(kNotePt) - 1.0}, kNotePt, Align::kLeft,
           {70, 70, 70});
  }
  c.Line({{f.x0, f.y0}, {f.x0, f.y1}, {f.x1, f.y1}}, kBlack, 0.5);  // open on the right, where the notes run
  if (spec.reference) {
    const double rx = px(spec.reference->at);
    c.Line({{rx, f.y0}, {rx, f.y1}}, {200, 0, 0}, 0.6, true);
    c.Text(spec.reference->label, {rx + 2.0, f.y0 - 2.0}, kNotePt, Align::kLeft, {200, 0, 0});
  }
  double y = DrawHeading(c, title, subtitle);
  if (!spec.series.empty()) {
    double at = f.x0;
    y += kLegendRow - 1.5;
    for (std::size_t j = 0; j < spec.series.size(); ++j) {
      const Rgb colour = j < spec.colours.size() ? spec.colours[j] : SeriesColour(0);
      c.FillBox({at, y - 4.5, at + 10.0, y}, colour);
      c.Text(spec.series[j], {at + 13.0, y}, kTickPt);
      at += 13.0 + TextWidth(spec.series[j], kTickPt) + 12.0;
    }
  }
  return c;
}

Canvas Beside(const std::vector<Canvas>& figures, double gap_pt) {
  Canvas out(0.0, 0.0);
  double at = 0.0;
  for (const Canvas& f : figures) {
    out.Place(f, {at, 0.0});
    at += f.width() + gap_pt;
  }
  return out;
}

Canvas Below(const std::vector<Canvas>& figures, double gap_pt) {
  Canvas out(0.0, 0.0);
  double at = 0.0;
  for (const Canvas& f : figures) {
    out.Place(f, {0.0, at});
    at += f.height() + gap_pt;
  }
  return out;
}

}  // namespace dic::fig
