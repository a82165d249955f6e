#include "ctdic/plots.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "dic/png_io.hpp"

namespace ctdic {
namespace {

const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kGrey(150, 150, 150);
const cv::Scalar kLight(235, 235, 235);

// Rounded tick spacing giving about `count` ticks over [lo, hi].
double TickStep(double lo, double hi, int count) {
  const double raw = (hi - lo) / std::max(count, 1);
  if (!(raw > 0)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= raw) return m * p;
  }
  return 10.0 * p;
}

std::string Format(double v) {
  char b[32];
  if (std::abs(v) < 1e-12) return "0";
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

void Text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.45, int thickness = 1,
          const cv::Scalar& colour = kBlack) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, thickness, cv::LINE_AA);
}

int TextWidth(const std::string& s, double scale = 0.45, int thickness = 1) {
  int base = 0;
  return cv::getTextSize(s, cv::FONT_HERSHEY_SIMPLEX, scale, thickness, &base).width;
}

void DashedLine(cv::Mat& img, cv::Point a, cv::Point b, const cv::Scalar& c, int thickness) {
  const double length = std::hypot(b.x - a.x, b.y - a.y);
  const int dashes = std::max(1, static_cast<int>(length / 8));
  for (int k = 0; k < dashes; k += 2) {
    const double t0 = static_cast<double>(k) / dashes, t1 = std::min(1.0, static_cast<double>(k + 1) / dashes);
    cv::line(img, {static_cast<int>(a.x + t0 * (b.x - a.x)), static_cast<int>(a.y + t0 * (b.y - a.y))},
             {static_cast<int>(a.x + t1 * (b.x - a.x)), static_cast<int>(a.y + t1 * (b.y - a.y))}, c, thickness,
             cv::LINE_AA);
  }
}

cv::Vec3b Colour(double t, bool diverging) {
  t = std::clamp(t, 0.0, 1.0);
  if (diverging) {
    // Blue (0) - white (0.5) - red (1).
    const double a = std::abs(2.0 * t - 1.0);
    const auto mix = [a](double full) { return static_cast<uchar>(std::lround(255.0 + (full - 255.0) * a)); };
    return t < 0.5 ? cv::Vec3b(mix(180), mix(90), mix(30)) : cv::Vec3b(mix(30), mix(40), mix(190));
  }
  cv::Mat one(1, 1, CV_8U, cv::Scalar(static_cast<int>(std::lround(255 * t))));
  cv::Mat out;
  cv::applyColorMap(one, out, cv::COLORMAP_VIRIDIS);
  return out.at<cv::Vec3b>(0, 0);
}

}  // namespace

cv::Scalar SeriesColour(int index) {
  static const cv::Scalar colours[] = {{178, 114, 0}, {0, 94, 213}, {115, 158, 0}, {167, 121, 204},
                                       {0, 159, 230}, {233, 180, 86}, {66, 228, 240}, {0, 0, 0}};
  return colours[static_cast<std::size_t>(index) % 8];
}

cv::Mat DrawLinePlot(const std::vector<PlotLine>& lines, const PlotOptions& o) {
  cv::Mat img(o.height, o.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 78, right = 20, top = o.title.empty() ? 20 : 42, bottom = 56;
  const cv::Rect area(left, top, o.width - left - right, o.height - top - bottom);
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const PlotLine& l : lines) {
    for (std::size_t k = 0; k < l.x.size() && k < l.y.size(); ++k) {
      if (!std::isfinite(l.x[k]) || !std::isfinite(l.y[k])) continue;
      x0 = std::min(x0, l.x[k]);
      x1 = std::max(x1, l.x[k]);
      y0 = std::min(y0, l.y[k]);
      y1 = std::max(y1, l.y[k]);
    }
  }
  for (const auto& m : o.y_marks) {
    y0 = std::min(y0, m.first);
    y1 = std::max(y1, m.first);
  }
  if (!std::isfinite(x0)) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (o.x_range) std::tie(x0, x1) = *o.x_range;
  if (o.y_range) {
    std::tie(y0, y1) = *o.y_range;
  } else {
    const double pad = 0.06 * std::max(y1 - y0, 1e-12);
    y0 -= pad;
    y1 += pad;
  }
  if (x1 <= x0) x1 = x0 + 1;
  if (y1 <= y0) y1 = y0 + 1;
  const auto px = [&](double x) { return area.x + static_cast<int>(std::lround((x - x0) / (x1 - x0) * area.width)); };
  const auto py = [&](double y) {
    return area.y + area.height - static_cast<int>(std::lround((y - y0) / (y1 - y0) * area.height));
  };
  for (const auto& b : o.x_bands) {
    cv::rectangle(img, cv::Point(std::max(area.x, px(b.first)), area.y),
                  cv::Point(std::min(area.x + area.width, px(b.second)), area.y + area.height), cv::Scalar(230, 240, 250),
                  cv::FILLED);
  }
  for (const auto& b : o.y_bands) {
    cv::rectangle(img, cv::Point(area.x, std::max(area.y, py(b.second))),
                  cv::Point(area.x + area.width, std::min(area.y + area.height, py(b.first))), cv::Scalar(230, 240, 250),
                  cv::FILLED);
  }
  // Grid and ticks.
  const double xs = TickStep(x0, x1, 6), ys = TickStep(y0, y1, 6);
  for (double t = std::ceil(x0 / xs) * xs; t <= x1 + 1e-9 * xs; t += xs) {
    cv::line(img, {px(t), area.y}, {px(t), area.y + area.height}, kLight, 1);
    const std::string s = Format(t);
    Text(img, s, {px(t) - TextWidth(s) / 2, area.y + area.height + 18});
  }
  for (double t = std::ceil(y0 / ys) * ys; t <= y1 + 1e-9 * ys; t += ys) {
    cv::line(img, {area.x, py(t)}, {area.x + area.width, py(t)}, kLight, 1);
    const std::string s = Format(t);
    Text(img, s, {area.x - 8 - TextWidth(s), py(t) + 5});
  }
  if (y0 < 0 && y1 > 0) cv::line(img, {area.x, py(0)}, {area.x + area.width, py(0)}, kGrey, 1);
  for (const auto& m : o.x_marks) {
    DashedLine(img, {px(m.first), area.y}, {px(m.first), area.y + area.height}, kGrey, 1);
    Text(img, m.second, {px(m.first) + 4, area.y + 14}, 0.4, 1, kGrey);
  }
  for (const auto& m : o.y_marks) {
    DashedLine(img, {area.x, py(m.first)}, {area.x + area.width, py(m.first)}, kGrey, 1);
    Text(img, m.second, {area.x + 6, py(m.first) - 5}, 0.4, 1, kGrey);
  }
  cv::rectangle(img, area, kBlack, 1);
  // Lines, clipped to the plot area.
  cv::Mat plot = img(area);
  for (const PlotLine& l : lines) {
    cv::Point last;
    bool have = false;
    for (std::size_t k = 0; k < l.x.size() && k < l.y.size(); ++k) {
      if (!std::isfinite(l.x[k]) || !std::isfinite(l.y[k])) {
        have = false;
        continue;
      }
      const cv::Point p(px(l.x[k]) - area.x, py(l.y[k]) - area.y);
      if (have) {
        if (l.dashed) {
          DashedLine(plot, last, p, l.colour, 2);
        } else {
          cv::line(plot, last, p, l.colour, 2, cv::LINE_AA);
        }
      }
      if (l.markers) cv::circle(plot, p, 3, l.colour, cv::FILLED, cv::LINE_AA);
      last = p;
      have = true;
    }
  }
  // Legend, top left inside the plot.
  int row = 0;
  for (const PlotLine& l : lines) {
    if (l.label.empty()) continue;
    const int y = area.y + 16 + 18 * row++;
    const cv::Point a(area.x + area.width - 210, y - 4), b(area.x + area.width - 180, y - 4);
    if (l.dashed) {
      DashedLine(img, a, b, l.colour, 2);
    } else {
      cv::line(img, a, b, l.colour, 2, cv::LINE_AA);
    }
    Text(img, l.label, {area.x + area.width - 174, y}, 0.42);
  }
  if (!o.title.empty()) Text(img, o.title, {left, 26}, 0.55, 1);
  Text(img, o.x_label, {area.x + area.width / 2 - TextWidth(o.x_label) / 2, o.height - 14}, 0.48);
  // The y label, turned.
  if (!o.y_label.empty()) {
    const int w = TextWidth(o.y_label, 0.48) + 4;
    cv::Mat label(22, w, CV_8UC3, cv::Scalar(255, 255, 255));
    Text(label, o.y_label, {2, 16}, 0.48);
    cv::Mat turned;
    cv::rotate(label, turned, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int y = std::max(0, area.y + area.height / 2 - turned.rows / 2);
    if (y + turned.rows <= img.rows) turned.copyTo(img(cv::Rect(4, y, turned.cols, turned.rows)));
  }
  return img;
}

void WritePng(const cv::Mat& image, const std::string& path) {
  dic::WritePng(path, dic::PngViewOf(image));
}

cv::Mat DrawScalarMap(const std::vector<double>& values, int cols, int rows, const MapOptions& o) {
  // Cells scaled so the map is about 560 px wide, with the physical aspect ratio.
  const double width_mm = cols * o.cell_width_mm, height_mm = rows * o.cell_height_mm;
  const double scale = 560.0 / std::max(width_mm, 1e-9);
  const int map_w = std::max(1, static_cast<int>(std::lround(width_mm * scale)));
  const int map_h = std::max(1, static_cast<int>(std::lround(height_mm * scale)));
  const int left = 20, top = 40, bar = 110;
  cv::Mat img(map_h + top + 56, map_w + left + bar, CV_8UC3, cv::Scalar(255, 255, 255));
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const double v = values[static_cast<std::size_t>(c + cols * r)];
      const cv::Vec3b colour = std::isfinite(v) ? Colour((v - o.lo) / (o.hi - o.lo), o.diverging) : cv::Vec3b(200, 200, 200);
      const int x0 = left + c * map_w / cols, x1 = left + (c + 1) * map_w / cols;
      const int y1 = top + map_h - r * map_h / rows, y0 = top + map_h - (r + 1) * map_h / rows;
      cv::rectangle(img, cv::Point(x0, y0), cv::Point(x1 - 1, y1 - 1), cv::Scalar(colour[0], colour[1], colour[2]),
                    cv::FILLED);
    }
  }
  cv::rectangle(img, cv::Rect(left, top, map_w, map_h), kBlack, 1);
  for (const auto& m : o.row_marks) {
    const int y = top + map_h - static_cast<int>(std::lround(m.first / rows * map_h));
    DashedLine(img, {left, y}, {left + map_w, y}, kBlack, 1);
    Text(img, m.second, {left + 4, y - 4}, 0.4);
  }
  Text(img, o.title, {left, 26}, 0.55);
  // Colour bar.
  const int bx = left + map_w + 18, bw = 18;
  for (int y = 0; y < map_h; ++y) {
    const cv::Vec3b c = Colour(1.0 - static_cast<double>(y) / std::max(map_h - 1, 1), o.diverging);
    cv::line(img, {bx, top + y}, {bx + bw, top + y}, cv::Scalar(c[0], c[1], c[2]), 1);
  }
  cv::rectangle(img, cv::Rect(bx, top, bw, map_h), kBlack, 1);
  Text(img, Format(o.hi), {bx + bw + 4, top + 10}, 0.4);
  Text(img, Format(o.lo), {bx + bw + 4, top + map_h}, 0.4);
  Text(img, o.unit, {bx - 4, top + map_h + 20}, 0.4);
  // Scale bar: a round length near a fifth of the width.
  const double length_mm = TickStep(0, width_mm, 5);
  const int length_px = static_cast<int>(std::lround(length_mm * scale));
  const int sy = top + map_h + 24;
  cv::line(img, {left, sy}, {left + length_px, sy}, kBlack, 3);
  Text(img, Format(length_mm) + " mm", {left + length_px + 8, sy + 5}, 0.42);
  return img;
}

cv::Mat Stack(const std::vector<cv::Mat>& images, bool horizontal) {
  int w = 0, h = 0;
  for (const cv::Mat& m : images) {
    if (horizontal) {
      w += m.cols;
      h = std::max(h, m.rows);
    } else {
      h += m.rows;
      w = std::max(w, m.cols);
    }
  }
  cv::Mat out(std::max(h, 1), std::max(w, 1), CV_8UC3, cv::Scalar(255, 255, 255));
  int at = 0;
  for (const cv::Mat& m : images) {
    const cv::Rect r = horizontal ? cv::Rect(at, 0, m.cols, m.rows) : cv::Rect(0, at, m.cols, m.rows);
    m.copyTo(out(r));
    at += horizontal ? m.cols : m.rows;
  }
  return out;
}

cv::Mat DrawLoadCurves(const std::vector<CurveLine>& lines, const std::string& stress_title) {
  const auto plot_lines = [&](bool stress) {
    std::vector<PlotLine> out;
    for (const CurveLine& c : lines) {
      PlotLine l;
      l.label = c.label;
      l.colour = SeriesColour(c.colour);
      l.dashed = c.dashed;
      l.x = c.curve->shear_mm;
      l.y = stress ? c.curve->stress_kpa : c.curve->vertical_mm;
      out.push_back(l);
    }
    return out;
  };
  PlotOptions a, b;
  a.title = stress_title;
  a.x_label = "shear displacement (mm)";
  a.y_label = "shear stress (kPa)";
  b.title = "Vertical displacement (up +)";
  b.x_label = a.x_label;
  b.y_label = "vertical displacement (mm)";
  return Stack({DrawLinePlot(plot_lines(true), a), DrawLinePlot(plot_lines(false), b)}, true);
}

}  // namespace ctdic
