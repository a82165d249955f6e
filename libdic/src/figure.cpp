#include "dic/figure.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "detail/io_common.hpp"
#include "dic/png_io.hpp"
#include "dic/volume_io.hpp"

namespace dic::fig {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

// The Hershey font's capital height at scale 1, in pixels: every size is scaled from it.
double HersheyCap() {
  static const double cap = [] {
    int base = 0;
    return static_cast<double>(cv::getTextSize("H", kFont, 1.0, 1, &base).height);
  }();
  return cap;
}

// Dash and gap lengths of a dashed line of `width_pt`, the same in both copies.
double DashOn(double width_pt) { return std::max(2.5, 4.0 * width_pt); }
double DashOff(double width_pt) { return 0.6 * DashOn(width_pt); }

// A polyline cut into its dashes.
std::vector<std::vector<Pt>> Dashes(const std::vector<Pt>& line, double on, double off) {
  std::vector<std::vector<Pt>> out;
  bool drawing = true;
  double left = on;
  std::vector<Pt> current;
  if (!line.empty()) current.push_back(line.front());
  for (std::size_t k = 1; k < line.size(); ++k) {
    Pt a = line[k - 1];
    const Pt b = line[k];
    double length = std::hypot(b.x - a.x, b.y - a.y);
    while (length > 0.0) {
      const double step = std::min(left, length);
      const double t = step / length;
      a = {a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)};
      length -= step;
      left -= step;
      if (drawing) current.push_back(a);
      if (left <= 1e-12) {
        if (drawing && current.size() > 1) out.push_back(current);
        current.clear();
        drawing = !drawing;
        left = drawing ? on : off;
        if (drawing) current.push_back(a);
      }
    }
  }
  if (drawing && current.size() > 1) out.push_back(current);
  return out;
}

cv::Scalar Bgr(Rgb c) { return cv::Scalar(c.b, c.g, c.r); }

constexpr int kShift = 3;  // OpenCV's fractional bits for sub-pixel coordinates

std::vector<cv::Point> Pixels(const std::vector<Pt>& points, double s) {
  std::vector<cv::Point> out;
  out.reserve(points.size());
  for (const Pt& p : points) {
    out.emplace_back(static_cast<int>(std::lround(p.x * s * (1 << kShift))),
                     static_cast<int>(std::lround(p.y * s * (1 << kShift))));
  }
  return out;
}

// Blends `colour` into `image` where `mask` (8-bit, same size as the region) is set, by its value.
void BlendMask(cv::Mat& image, const cv::Mat& mask, cv::Point at, Rgb colour, double opacity) {
  const cv::Rect region = cv::Rect(at, mask.size()) & cv::Rect(0, 0, image.cols, image.rows);
  if (region.empty()) return;
  const uint8_t c[3] = {colour.b, colour.g, colour.r};
  for (int y = region.y; y < region.y + region.height; ++y) {
    auto* row = image.ptr<uint8_t>(y);
    const auto* m = mask.ptr<uint8_t>(y - at.y);
    for (int x = region.x; x < region.x + region.width; ++x) {
      const double a = opacity * m[x - at.x] / 255.0;
      if (a <= 0.0) continue;
      for (int k = 0; k < 3; ++k) {
        row[3 * x + k] = static_cast<uint8_t>(std::lround((1.0 - a) * row[3 * x + k] + a * c[k]));
      }
    }
  }
}

void DrawText(cv::Mat& image, const Shape& t, double s) {
  const double scale = CapHeight(t.size_pt) * s / HersheyCap();
  const int thickness = std::max(1, static_cast<int>(std::lround(t.size_pt * s / 18.0)));
  int base = 0;
  const cv::Size size = cv::getTextSize(t.text, kFont, scale, thickness, &base);
  const double width_px = TextWidth(t.text, t.size_pt) * s;
  const double shift = t.align == Align::kLeft ? 0.0 : t.align == Align::kCentre ? 0.5 * width_px : width_px;
  // The glyphs into a mask of their own, then blended: the same path for turned text.
  const int pad = 2 + thickness;
  const int ascent = size.height + pad, descent = base + pad;
  cv::Mat mask(ascent + descent, size.width + 2 * pad, CV_8U, cv::Scalar(0));
  cv::putText(mask, t.text, {pad, ascent}, kFont, scale, cv::Scalar(255), thickness, cv::LINE_AA);
  const double px = t.points[0].x * s, py = t.points[0].y * s;
  if (!t.vertical) {
    BlendMask(image, mask,
              {static_cast<int>(std::lround(px - shift)) - pad, static_cast<int>(std::lround(py)) - ascent},
              t.colour, 1.0);
    return;
  }
  cv::Mat turned;
  cv::rotate(mask, turned, cv::ROTATE_90_COUNTERCLOCKWISE);
  // The mask's (u, v) lands at (v, cols - 1 - u); its baseline start (pad + shift, ascent) at the anchor.
  const double u = pad + shift;
  BlendMask(
      image, turned,
      {static_cast<int>(std::lround(px)) - ascent, static_cast<int>(std::lround(py - (mask.cols - 1 - u)))},
      t.colour, 1.0);
}

void DrawCells(cv::Mat& image, const Shape& c, double s) {
  for (int r = 0; r < c.rows; ++r) {
    const int y0 = static_cast<int>(std::lround((c.box.y0 + r * c.box.height() / c.rows) * s));
    const int y1 = static_cast<int>(std::lround((c.box.y0 + (r + 1) * c.box.height() / c.rows) * s));
    for (int k = 0; k < c.cols; ++k) {
      const int x0 = static_cast<int>(std::lround((c.box.x0 + k * c.box.width() / c.cols) * s));
      const int x1 = static_cast<int>(std::lround((c.box.x0 + (k + 1) * c.box.width() / c.cols) * s));
      if (x1 > x0 && y1 > y0) {
        cv::rectangle(image, cv::Rect(x0, y0, x1 - x0, y1 - y0),
                      Bgr(c.cells[static_cast<std::size_t>(k + c.cols * r)]), cv::FILLED);
      }
    }
  }
}

cv::Mat RasterBgr(const Canvas& canvas, double dpi) {
  const double s = dpi / 72.0;
  cv::Mat image(std::max(1, static_cast<int>(std::ceil(canvas.height() * s))),
                std::max(1, static_cast<int>(std::ceil(canvas.width() * s))), CV_8UC3,
                cv::Scalar(255, 255, 255));
  for (const Shape& shape : canvas.shapes()) {
    switch (shape.kind) {
      case Shape::Kind::kLine: {
        const int thickness = std::max(1, static_cast<int>(std::lround(shape.width_pt * s)));
        const std::vector<std::vector<Pt>> pieces =
            shape.dashed ? Dashes(shape.points, DashOn(shape.width_pt), DashOff(shape.width_pt))
                         : std::vector<std::vector<Pt>>{shape.points};
        for (const auto& piece : pieces) {
          if (piece.size() < 2) continue;
          const std::vector<std::vector<cv::Point>> lines = {Pixels(piece, s)};
          cv::polylines(image, lines, false, Bgr(shape.colour), thickness, cv::LINE_AA, kShift);
        }
        break;
      }
      case Shape::Kind::kFill: {
        if (shape.points.size() < 3) break;
        const std::vector<std::vector<cv::Point>> polygon = {Pixels(shape.points, s)};
        if (shape.opacity >= 1.0) {
          cv::fillPoly(image, polygon, Bgr(shape.colour), cv::LINE_AA, kShift);
        } else {
          // The mask covers the polygon's bounding box only, moved by whole pixels (the same coverage).
          cv::Rect box = cv::boundingRect(polygon[0]);
          box = cv::Rect((box.x >> kShift) - 2, (box.y >> kShift) - 2, (box.width >> kShift) + 6,
                         (box.height >> kShift) + 6);
          std::vector<std::vector<cv::Point>> moved = polygon;
          for (cv::Point& p : moved[0]) p -= cv::Point(box.x << kShift, box.y << kShift);
          cv::Mat mask(box.size(), CV_8U, cv::Scalar(0));
          cv::fillPoly(mask, moved, cv::Scalar(255), cv::LINE_AA, kShift);
          BlendMask(image, mask, box.tl(), shape.colour, shape.opacity);
        }
        break;
      }
      case Shape::Kind::kText:
        DrawText(image, shape, s);
        break;
      case Shape::Kind::kCells:
        DrawCells(image, shape, s);
        break;
    }
  }
  return image;
}

std::string Hex(Rgb c) {
  char b[8];
  std::snprintf(b, sizeof b, "#%02x%02x%02x", c.r, c.g, c.b);
  return b;
}

std::string Num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  std::string s = b;
  while (!s.empty() && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s == "-0" ? "0" : s;
}

std::string Escaped(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string PointList(const std::vector<Pt>& points) {
  std::string out;
  for (const Pt& p : points) out += (out.empty() ? "" : " ") + Num(p.x) + "," + Num(p.y);
  return out;
}

void SvgCells(std::ostringstream& svg, const Shape& c) {
  // One rectangle per run of equal cells along a row.
  svg << "<g shape-rendering=\"crispEdges\">\n";
  const double cw = c.box.width() / c.cols, ch = c.box.height() / c.rows;
  for (int r = 0; r < c.rows; ++r) {
    int start = 0;
    for (int k = 1; k <= c.cols; ++k) {
      const auto at = [&](int i) { return c.cells[static_cast<std::size_t>(i + c.cols * r)]; };
      if (k < c.cols && at(k) == at(start)) continue;
      svg << "<rect x=\"" << Num(c.box.x0 + start * cw) << "\" y=\"" << Num(c.box.y0 + r * ch)
          << "\" width=\"" << Num((k - start) * cw + 0.02) << "\" height=\"" << Num(ch + 0.02) << "\" fill=\""
          << Hex(at(start)) << "\"/>\n";
      start = k;
    }
  }
  svg << "</g>\n";
}

}  // namespace

void Canvas::Extend(double width_pt, double height_pt) {
  width_ = std::max(width_, width_pt);
  height_ = std::max(height_, height_pt);
}

void Canvas::Line(std::vector<Pt> points, Rgb colour, double width_pt, bool dashed) {
  Shape s;
  s.kind = Shape::Kind::kLine;
  s.points = std::move(points);
  s.colour = colour;
  s.width_pt = width_pt;
  s.dashed = dashed;
  shapes_.push_back(std::move(s));
}

void Canvas::Fill(std::vector<Pt> polygon, Rgb colour, double opacity) {
  Shape s;
  s.kind = Shape::Kind::kFill;
  s.points = std::move(polygon);
  s.colour = colour;
  s.opacity = opacity;
  shapes_.push_back(std::move(s));
}

void Canvas::FillBox(const Box& b, Rgb colour, double opacity) {
  Fill({{b.x0, b.y0}, {b.x1, b.y0}, {b.x1, b.y1}, {b.x0, b.y1}}, colour, opacity);
}

void Canvas::Frame(const Box& b, Rgb colour, double width_pt) {
  Line({{b.x0, b.y0}, {b.x1, b.y0}, {b.x1, b.y1}, {b.x0, b.y1}, {b.x0, b.y0}}, colour, width_pt);
}

void Canvas::Text(std::string text, Pt baseline, double size_pt, Align align, Rgb colour, bool vertical) {
  if (text.empty()) return;
  Shape s;
  s.kind = Shape::Kind::kText;
  s.text = std::move(text);
  s.points = {baseline};
  s.size_pt = size_pt;
  s.align = align;
  s.colour = colour;
  s.vertical = vertical;
  shapes_.push_back(std::move(s));
}

void Canvas::Cells(const Box& box, int cols, int rows, std::vector<Rgb> cells) {
  if (cols <= 0 || rows <= 0 ||
      cells.size() != static_cast<std::size_t>(cols) * static_cast<std::size_t>(rows))
    return;
  Shape s;
  s.kind = Shape::Kind::kCells;
  s.box = box;
  s.cols = cols;
  s.rows = rows;
  s.cells = std::move(cells);
  shapes_.push_back(std::move(s));
}

void Canvas::Arrow(Pt from, Pt to, Rgb colour, double width_pt, double head_pt) {
  const double dx = to.x - from.x, dy = to.y - from.y, length = std::hypot(dx, dy);
  if (!(length > 0.0)) return;
  const double head = std::min(head_pt, length);
  const double ux = dx / length, uy = dy / length;
  const Pt base{to.x - head * ux, to.y - head * uy};
  if (length > head) Line({from, base}, colour, width_pt);
  const double half = 0.45 * head;
  Fill({to, {base.x - half * uy, base.y + half * ux}, {base.x + half * uy, base.y - half * ux}}, colour);
}

void Canvas::Place(const Canvas& other, Pt at) {
  for (Shape s : other.shapes_) {
    for (Pt& p : s.points) p = {p.x + at.x, p.y + at.y};
    s.box = {s.box.x0 + at.x, s.box.y0 + at.y, s.box.x1 + at.x, s.box.y1 + at.y};
    shapes_.push_back(std::move(s));
  }
  Extend(at.x + other.width_, at.y + other.height_);
}

double TextWidth(const std::string& text, double size_pt) {
  int base = 0;
  const double w = cv::getTextSize(text, kFont, 1.0, 1, &base).width;
  return w * CapHeight(size_pt) / HersheyCap();
}

Box TextBox(const std::string& text, Pt baseline, double size_pt, Align align) {
  const double w = TextWidth(text, size_pt);
  const double x0 = align == Align::kLeft     ? baseline.x
                    : align == Align::kCentre ? baseline.x - 0.5 * w
                                              : baseline.x - w;
  return {x0, baseline.y - CapHeight(size_pt), x0 + w, baseline.y + 0.25 * size_pt};
}

Raster Rasterise(const Canvas& canvas, double dpi) {
  const cv::Mat bgr = RasterBgr(canvas, dpi);
  Raster r;
  r.width = bgr.cols;
  r.height = bgr.rows;
  r.rgb.resize(static_cast<std::size_t>(bgr.total()) * 3);
  for (int y = 0; y < bgr.rows; ++y) {
    const auto* row = bgr.ptr<uint8_t>(y);
    for (int x = 0; x < bgr.cols; ++x) {
      const std::size_t at = 3 * (static_cast<std::size_t>(y) * bgr.cols + x);
      r.rgb[at] = row[3 * x + 2];
      r.rgb[at + 1] = row[3 * x + 1];
      r.rgb[at + 2] = row[3 * x];
    }
  }
  return r;
}

std::string SvgOf(const Canvas& canvas) {
  std::ostringstream svg;
  svg << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << Num(canvas.width()) << "pt\" height=\""
      << Num(canvas.height()) << "pt\" viewBox=\"0 0 " << Num(canvas.width()) << " " << Num(canvas.height())
      << "\">\n<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n";
  for (const Shape& s : canvas.shapes()) {
    switch (s.kind) {
      case Shape::Kind::kLine:
        if (s.points.size() < 2) break;
        svg << "<polyline points=\"" << PointList(s.points) << "\" fill=\"none\" stroke=\"" << Hex(s.colour)
            << "\" stroke-width=\"" << Num(s.width_pt)
            << "\" stroke-linejoin=\"round\" stroke-linecap=\"round\"";
        if (s.dashed)
          svg << " stroke-dasharray=\"" << Num(DashOn(s.width_pt)) << " " << Num(DashOff(s.width_pt)) << "\"";
        svg << "/>\n";
        break;
      case Shape::Kind::kFill:
        if (s.points.size() < 3) break;
        svg << "<polygon points=\"" << PointList(s.points) << "\" fill=\"" << Hex(s.colour) << "\"";
        if (s.opacity < 1.0) svg << " fill-opacity=\"" << Num(s.opacity) << "\"";
        svg << "/>\n";
        break;
      case Shape::Kind::kText: {
        const Pt p = s.points[0];
        const char* anchor = s.align == Align::kLeft ? "start" : s.align == Align::kCentre ? "middle" : "end";
        svg << "<text x=\"" << Num(p.x) << "\" y=\"" << Num(p.y)
            << "\" font-family=\"Helvetica, Arial, 'DejaVu Sans', sans-serif\" font-size=\"" << Num(s.size_pt)
            << "\" text-anchor=\"" << anchor << "\" textLength=\"" << Num(TextWidth(s.text, s.size_pt))
            << "\" lengthAdjust=\"spacingAndGlyphs\" fill=\"" << Hex(s.colour) << "\"";
        if (s.vertical) svg << " transform=\"rotate(-90 " << Num(p.x) << " " << Num(p.y) << ")\"";
        svg << ">" << Escaped(s.text) << "</text>\n";
        break;
      }
      case Shape::Kind::kCells:
        SvgCells(svg, s);
        break;
    }
  }
  svg << "</svg>\n";
  return svg.str();
}

std::string SvgPathOf(const std::string& png_path) {
  const std::string::size_type dot = png_path.rfind('.');
  const std::string::size_type slash = png_path.find_last_of('/');
  const bool has_extension = dot != std::string::npos && (slash == std::string::npos || dot > slash);
  return (has_extension ? png_path.substr(0, dot) : png_path) + ".svg";
}

std::vector<std::string> WriteFigure(const Canvas& canvas, const std::string& png_path) {
  const std::string svg_path = SvgPathOf(png_path);
  detail::AtomicOutput png(png_path), svg(svg_path);
  const cv::Mat image = RasterBgr(canvas, kPngDpi);
  try {
    WritePng(png.temp_path(), PngViewOf(image));
  } catch (const VolumeIoError& e) {
    throw VolumeIoError(png_path, e.reason());
  }
  {
    std::ofstream out(svg.temp_path(), std::ios::binary);
    out << SvgOf(canvas);
    if (!out.flush()) throw VolumeIoError(svg_path, "cannot write the file");
  }
  png.Commit();
  svg.Commit();
  return {png_path, svg_path};
}

}  // namespace dic::fig
