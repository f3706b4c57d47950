#pragma once
// A small SVG plot: a data window mapped onto a pixel box, with axes, ticks and labels, and the
// marks the run report draws (points, lines, circles, bars). Colours come from the report's CSS
// classes, so a plot holds no style of its own.
#include <string>
#include <string_view>
#include <vector>

namespace handeye::report {

struct Range {
  double min = 0.0;
  double max = 1.0;
};

// Text safe inside HTML or SVG: & < > " escaped.
std::string html_escape(std::string_view text);

class SvgPlot {
 public:
  // width x height pixels; the data window x, y. equal_scale: one mm is as long on both axes (the
  // window is widened on one axis to fit), as a profile or a projection of the cell needs.
  SvgPlot(double width, double height, Range x, Range y, bool equal_scale = false);

  void axes(std::string_view x_label, std::string_view y_label);
  void title(std::string_view text);
  void point(double x, double y, double radius_px, std::string_view css_class);
  void line(double x0, double y0, double x1, double y1, std::string_view css_class);
  void polyline(const std::vector<double>& xs, const std::vector<double>& ys, std::string_view css_class);
  void circle(double cx, double cy, double radius, std::string_view css_class);        // radius in data units
  void bar(double x_centre, double half_width, double y, std::string_view css_class);  // from 0 to y
  void text(double x, double y, std::string_view text, std::string_view css_class);
  // A horizontal line across the window at y, labelled at its right end.
  void threshold(double y, std::string_view label);

  const Range& x_range() const { return x_; }
  const Range& y_range() const { return y_; }
  std::string str() const;

 private:
  double px(double x) const;
  double py(double y) const;

  double width_, height_;
  double left_ = 56, right_ = 12, top_ = 26, bottom_ = 38;
  Range x_, y_;
  std::string body_;
};

// A data range around `values` with a margin, never empty; `include_zero` for bars.
Range range_of(const std::vector<double>& values, double margin_fraction = 0.05, bool include_zero = false);

}  // namespace handeye::report
