// Figures as a list of shapes laid out in points (1/72 inch) at the width they are printed at, and
// written from that one list as a PNG at 300 dpi and as an SVG beside it: the two copies cannot
// drift apart, type sizes hold at print size, and tests can read where everything went.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace dic::fig {

// Widths a figure is laid out for: a page (17 cm) or a column (8.5 cm) of a journal.
constexpr double kPageWidthPt = 481.9;
constexpr double kColumnWidthPt = 241.0;
constexpr double kPngDpi = 300.0;
// Type sizes at print size (pt): journals ask for 6-8 pt at the least.
constexpr double kTitlePt = 9.0;
constexpr double kLabelPt = 8.0;
constexpr double kTickPt = 7.0;
constexpr double kNotePt = 6.5;

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb& o) const { return r == o.r && g == o.g && b == o.b; }
};
constexpr Rgb kBlack{0, 0, 0};
constexpr Rgb kWhite{255, 255, 255};
constexpr Rgb kGrey{150, 150, 150};
constexpr Rgb kNoData{170, 170, 170};

// A point in the figure, y down from its top edge (pt).
struct Pt {
  double x = 0.0, y = 0.0;
};

struct Box {
  double x0 = 0.0, y0 = 0.0, x1 = 0.0, y1 = 0.0;
  double width() const { return x1 - x0; }
  double height() const { return y1 - y0; }
  bool Contains(const Pt& p, double slack = 0.0) const {
    return p.x >= x0 - slack && p.x <= x1 + slack && p.y >= y0 - slack && p.y <= y1 + slack;
  }
  bool Overlaps(const Box& o) const { return x0 < o.x1 && o.x0 < x1 && y0 < o.y1 && o.y0 < y1; }
};

enum class Align { kLeft, kCentre, kRight };

struct Shape {
  enum class Kind { kLine, kFill, kText, kCells };
  Kind kind = Kind::kLine;
  std::vector<Pt> points;  // kLine: a polyline; kFill: a closed polygon
  Rgb colour;              // the stroke, the fill or the text
  double width_pt = 0.5;   // kLine
  bool dashed = false;     // kLine
  double opacity = 1.0;    // kFill
  // kText: baseline at points[0], turned a quarter counter-clockwise when `vertical`.
  std::string text;
  double size_pt = kLabelPt;
  Align align = Align::kLeft;
  bool vertical = false;
  // kCells: `cols` x `rows` cells filling `box`, row 0 at the top.
  Box box;
  int cols = 0, rows = 0;
  std::vector<Rgb> cells;
};

// A figure being drawn: shapes appended in drawing order, later ones on top.
class Canvas {
 public:
  Canvas(double width_pt, double height_pt) : width_(width_pt), height_(height_pt) {}

  double width() const { return width_; }
  double height() const { return height_; }
  const std::vector<Shape>& shapes() const { return shapes_; }
  // Makes the figure at least this large (white where nothing is drawn).
  void Extend(double width_pt, double height_pt);

  void Line(std::vector<Pt> points, Rgb colour, double width_pt = 0.5, bool dashed = false);
  void Fill(std::vector<Pt> polygon, Rgb colour, double opacity = 1.0);
  void FillBox(const Box& box, Rgb colour, double opacity = 1.0);
  void Frame(const Box& box, Rgb colour = kBlack, double width_pt = 0.5);
  void Text(std::string text, Pt baseline, double size_pt = kLabelPt, Align align = Align::kLeft,
            Rgb colour = kBlack, bool vertical = false);
  void Cells(const Box& box, int cols, int rows, std::vector<Rgb> cells);
  // A shaft and a filled head of `head_pt`, the head's tip at `to`.
  void Arrow(Pt from, Pt to, Rgb colour, double width_pt, double head_pt);
  // Draws `other` with its top-left corner at `at`, growing this canvas to hold it.
  void Place(const Canvas& other, Pt at);

 private:
  double width_, height_;
  std::vector<Shape> shapes_;
};

// The advance of `text` at `size_pt`, as both copies draw it (the SVG's text is fitted to it).
double TextWidth(const std::string& text, double size_pt);
// The height of a capital above the baseline.
inline double CapHeight(double size_pt) { return 0.72 * size_pt; }
// The box `text` covers, drawn as Canvas::Text would draw it (horizontal).
Box TextBox(const std::string& text, Pt baseline, double size_pt, Align align);

// Pixels of the figure at `dpi`, RGB row by row (for tests and the PNG).
struct Raster {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
};
Raster Rasterise(const Canvas& canvas, double dpi = kPngDpi);
std::string SvgOf(const Canvas& canvas);

// Writes `png_path` at 300 dpi and, beside it, the SVG of the same shapes (the name with .svg), each
// atomically; returns both paths. Throws VolumeIoError naming the file where either cannot be written.
std::vector<std::string> WriteFigure(const Canvas& canvas, const std::string& png_path);
// The SVG's path beside a PNG's.
std::string SvgPathOf(const std::string& png_path);

}  // namespace dic::fig
