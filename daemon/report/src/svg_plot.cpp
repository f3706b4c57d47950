#include "svg_plot.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace handeye::report {

std::string html_escape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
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

namespace {

// 1, 2 or 5 times a power of ten, near span / 5.
double tick_step(double span) {
  const double raw = span / 5.0;
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  for (const double m : {1.0, 2.0, 5.0}) {
    if (m * power >= raw) return m * power;
  }
  return 10.0 * power;
}

std::string number(double v, double step) {
  const int decimals = std::clamp(static_cast<int>(-std::floor(std::log10(step))), 0, 6);
  const std::string s = fmt::format("{:.{}f}", v, decimals);
  return s.find_first_not_of("-0.") == std::string::npos ? std::string("0") : s;  // never "-0"
}

}  // namespace

Range range_of(const std::vector<double>& values, double margin_fraction, bool include_zero) {
  Range r{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  for (const double v : values) {
    if (!std::isfinite(v)) continue;
    r.min = std::min(r.min, v);
    r.max = std::max(r.max, v);
  }
  if (!std::isfinite(r.min)) return {0.0, 1.0};
  if (include_zero) {
    r.min = std::min(r.min, 0.0);
    r.max = std::max(r.max, 0.0);
  }
  double span = r.max - r.min;
  if (span <= 0.0) span = std::max(std::abs(r.max), 1e-3);
  if (!(include_zero && r.min == 0.0)) r.min -= margin_fraction * span;
  r.max += margin_fraction * span;
  return r;
}

SvgPlot::SvgPlot(double width, double height, Range x, Range y, bool equal_scale)
    : width_(width), height_(height), x_(x), y_(y) {
  if (!(x_.max > x_.min)) x_.max = x_.min + 1.0;
  if (!(y_.max > y_.min)) y_.max = y_.min + 1.0;
  if (equal_scale) {
    const double w = width_ - left_ - right_, h = height_ - top_ - bottom_;
    const double scale = std::max((x_.max - x_.min) / w, (y_.max - y_.min) / h);
    const double xc = 0.5 * (x_.min + x_.max), yc = 0.5 * (y_.min + y_.max);
    x_ = {xc - 0.5 * scale * w, xc + 0.5 * scale * w};
    y_ = {yc - 0.5 * scale * h, yc + 0.5 * scale * h};
  }
}

double SvgPlot::px(double x) const {
  return left_ + (x - x_.min) / (x_.max - x_.min) * (width_ - left_ - right_);
}
double SvgPlot::py(double y) const {
  return top_ + (y_.max - y) / (y_.max - y_.min) * (height_ - top_ - bottom_);
}

void SvgPlot::axes(std::string_view x_label, std::string_view y_label) {
  const double x0 = left_, x1 = width_ - right_, y0 = top_, y1 = height_ - bottom_;
  body_ += fmt::format(R"(<rect class="frame" x="{:.1f}" y="{:.1f}" width="{:.1f}" height="{:.1f}"/>)", x0, y0, x1 - x0,
                       y1 - y0);
  const double xs = tick_step(x_.max - x_.min), ys = tick_step(y_.max - y_.min);
  for (double t = std::ceil(x_.min / xs) * xs; t <= x_.max + 1e-9 * xs; t += xs) {
    body_ +=
        fmt::format(R"(<line class="tick" x1="{0:.1f}" y1="{1:.1f}" x2="{0:.1f}" y2="{2:.1f}"/>)", px(t), y1, y1 + 4);
    body_ += fmt::format(R"(<text class="ticklabel" x="{:.1f}" y="{:.1f}" text-anchor="middle">{}</text>)", px(t),
                         y1 + 15, number(t, xs));
  }
  for (double t = std::ceil(y_.min / ys) * ys; t <= y_.max + 1e-9 * ys; t += ys) {
    body_ +=
        fmt::format(R"(<line class="tick" x1="{0:.1f}" y1="{2:.1f}" x2="{1:.1f}" y2="{2:.1f}"/>)", x0 - 4, x0, py(t));
    body_ += fmt::format(R"(<text class="ticklabel" x="{:.1f}" y="{:.1f}" text-anchor="end">{}</text>)", x0 - 6,
                         py(t) + 4, number(t, ys));
  }
  body_ += fmt::format(R"(<text class="label" x="{:.1f}" y="{:.1f}" text-anchor="middle">{}</text>)", 0.5 * (x0 + x1),
                       height_ - 6, html_escape(x_label));
  body_ += fmt::format(
      R"svg(<text class="label" x="12" y="{0:.1f}" text-anchor="middle" transform="rotate(-90 12 {0:.1f})">{1}</text>)svg",
      0.5 * (y0 + y1), html_escape(y_label));
}

void SvgPlot::title(std::string_view text) {
  body_ += fmt::format(R"(<text class="plottitle" x="{:.1f}" y="16">{}</text>)", left_, html_escape(text));
}

void SvgPlot::point(double x, double y, double radius_px, std::string_view css_class) {
  body_ +=
      fmt::format(R"(<circle class="{}" cx="{:.1f}" cy="{:.1f}" r="{:.1f}"/>)", css_class, px(x), py(y), radius_px);
}

void SvgPlot::line(double x0, double y0, double x1, double y1, std::string_view css_class) {
  body_ += fmt::format(R"(<line class="{}" x1="{:.1f}" y1="{:.1f}" x2="{:.1f}" y2="{:.1f}"/>)", css_class, px(x0),
                       py(y0), px(x1), py(y1));
}

void SvgPlot::polyline(const std::vector<double>& xs, const std::vector<double>& ys, std::string_view css_class) {
  std::string points;
  for (std::size_t i = 0; i < std::min(xs.size(), ys.size()); ++i)
    points += fmt::format("{:.1f},{:.1f} ", px(xs[i]), py(ys[i]));
  body_ += fmt::format(R"(<polyline class="{}" points="{}"/>)", css_class, points);
}

void SvgPlot::circle(double cx, double cy, double radius, std::string_view css_class) {
  const double r = radius / (x_.max - x_.min) * (width_ - left_ - right_);
  body_ += fmt::format(R"(<circle class="{}" cx="{:.1f}" cy="{:.1f}" r="{:.1f}"/>)", css_class, px(cx), py(cy), r);
}

void SvgPlot::bar(double x_centre, double half_width, double y, std::string_view css_class) {
  const double x0 = px(x_centre - half_width), x1 = px(x_centre + half_width);
  const double top = std::min(py(y), py(0.0)), bottom = std::max(py(y), py(0.0));
  body_ += fmt::format(R"(<rect class="{}" x="{:.1f}" y="{:.1f}" width="{:.1f}" height="{:.1f}"/>)", css_class, x0, top,
                       x1 - x0, std::max(bottom - top, 0.5));
}

void SvgPlot::text(double x, double y, std::string_view text, std::string_view css_class) {
  body_ +=
      fmt::format(R"(<text class="{}" x="{:.1f}" y="{:.1f}">{}</text>)", css_class, px(x), py(y), html_escape(text));
}

void SvgPlot::threshold(double y, std::string_view label) {
  const double x0 = left_, x1 = width_ - right_;
  body_ +=
      fmt::format(R"(<line class="threshold" x1="{0:.1f}" y1="{2:.1f}" x2="{1:.1f}" y2="{2:.1f}"/>)", x0, x1, py(y));
  body_ += fmt::format(R"(<text class="thresholdlabel" x="{:.1f}" y="{:.1f}" text-anchor="end">{}</text>)", x1 - 4,
                       py(y) - 4, html_escape(label));
}

std::string SvgPlot::str() const {
  return fmt::format(
             R"(<svg xmlns="http://www.w3.org/2000/svg" width="{0:.0f}" height="{1:.0f}" viewBox="0 0 {0:.0f} {1:.0f}">)",
             width_, height_) +
         body_ + "</svg>\n";
}

}  // namespace handeye::report
