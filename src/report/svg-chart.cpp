#include "report/svg-chart.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace edgevln::report {
namespace {

constexpr double kWidth = 640, kHeight = 300;
constexpr double kLeft = 58, kRight = 150, kTop = 30, kBottom = 42;
constexpr const char* kPalette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
                                    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};

std::string number(double v, const char* format = "%.4g") {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, format, v);
  return buffer;
}

// Round tick values covering [lo, hi].
std::vector<double> ticks(double lo, double hi, int wanted = 5) {
  if (!(hi > lo)) return {lo};
  const double raw = (hi - lo) / wanted;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  double step = magnitude;
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * magnitude >= raw) {
      step = m * magnitude;
      break;
    }
  std::vector<double> out;
  for (double t = std::ceil(lo / step) * step; t <= hi + step * 1e-9; t += step)
    out.push_back(std::abs(t) < step * 1e-9 ? 0.0 : t);
  return out;
}

struct Axes {
  double x0, x1, y0, y1;
  double px(double x) const {
    return kLeft + (x1 > x0 ? (x - x0) / (x1 - x0) : 0.5) * (kWidth - kLeft - kRight);
  }
  double py(double y) const {
    return kHeight - kBottom - (y1 > y0 ? (y - y0) / (y1 - y0) : 0.5) * (kHeight - kTop - kBottom);
  }
};

void open_svg(std::ostringstream& out, const std::string& title) {
  out << "<svg class=\"chart\" viewBox=\"0 0 " << kWidth << ' ' << kHeight << "\" width=\""
      << kWidth << "\" height=\"" << kHeight << "\" role=\"img\"><title>" << escape_html(title)
      << "</title>"
      << "<text x=\"" << kWidth / 2 << "\" y=\"18\" text-anchor=\"middle\" class=\"chart-title\">"
      << escape_html(title) << "</text>";
}

void draw_y_axis(std::ostringstream& out, const Axes& a, const std::string& label) {
  for (double t : ticks(a.y0, a.y1)) {
    const double y = a.py(t);
    out << "<line x1=\"" << kLeft << "\" x2=\"" << kWidth - kRight << "\" y1=\"" << y << "\" y2=\""
        << y << "\" class=\"grid\"/><text x=\"" << kLeft - 6 << "\" y=\"" << y + 4
        << "\" text-anchor=\"end\">" << number(t) << "</text>";
  }
  out << "<text transform=\"translate(14," << (kTop + kHeight - kBottom) / 2
      << ") rotate(-90)\" text-anchor=\"middle\">" << escape_html(label) << "</text>";
}

void draw_legend(std::ostringstream& out, const std::vector<std::string>& names) {
  for (size_t k = 0; k < names.size(); ++k) {
    const double y = kTop + 8 + 18.0 * static_cast<double>(k);
    out << "<rect x=\"" << kWidth - kRight + 12 << "\" y=\"" << y - 9
        << "\" width=\"12\" height=\"12\" fill=\"" << series_colour(k) << "\"/><text x=\""
        << kWidth - kRight + 30 << "\" y=\"" << y + 1 << "\">" << escape_html(names[k])
        << "</text>";
  }
}

}  // namespace

const char* series_colour(size_t k) {
  return kPalette[k % (sizeof kPalette / sizeof *kPalette)];
}

std::string escape_html(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) switch (c) {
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
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  return out;
}

std::string render_svg(const LineChart& chart) {
  Axes a{INFINITY, -INFINITY, INFINITY, -INFINITY};
  for (const Series& s : chart.series)
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i)
      if (std::isfinite(s.x[i]) && std::isfinite(s.y[i])) {
        a.x0 = std::min(a.x0, s.x[i]);
        a.x1 = std::max(a.x1, s.x[i]);
        a.y0 = std::min(a.y0, s.y[i]);
        a.y1 = std::max(a.y1, s.y[i]);
      }
  std::ostringstream out;
  open_svg(out, chart.title);
  if (!std::isfinite(a.x0)) {
    out << "<text x=\"" << kWidth / 2 << "\" y=\"" << kHeight / 2
        << "\" text-anchor=\"middle\">no finite points</text></svg>";
    return out.str();
  }
  if (std::isfinite(chart.y_marker)) {
    a.y0 = std::min(a.y0, chart.y_marker);
    a.y1 = std::max(a.y1, chart.y_marker);
  }
  if (a.y0 == a.y1) {
    a.y0 -= 0.5;
    a.y1 += 0.5;
  }
  draw_y_axis(out, a, chart.y_label);
  for (double t : ticks(a.x0, a.x1))
    out << "<text x=\"" << a.px(t) << "\" y=\"" << kHeight - kBottom + 16
        << "\" text-anchor=\"middle\">" << number(t) << "</text>";
  out << "<text x=\"" << (kLeft + kWidth - kRight) / 2 << "\" y=\"" << kHeight - 6
      << "\" text-anchor=\"middle\">" << escape_html(chart.x_label) << "</text>";
  for (double m : chart.x_markers)
    out << "<line x1=\"" << a.px(m) << "\" x2=\"" << a.px(m) << "\" y1=\"" << kTop << "\" y2=\""
        << kHeight - kBottom << "\" class=\"marker\"/>";
  if (std::isfinite(chart.y_marker))
    out << "<line x1=\"" << kLeft << "\" x2=\"" << kWidth - kRight << "\" y1=\""
        << a.py(chart.y_marker) << "\" y2=\"" << a.py(chart.y_marker) << "\" class=\"marker\"/>";
  std::vector<std::string> names;
  for (size_t k = 0; k < chart.series.size(); ++k) {
    const Series& s = chart.series[k];
    names.push_back(s.name);
    std::string points;
    size_t count = 0;
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i)
      if (std::isfinite(s.x[i]) && std::isfinite(s.y[i])) {
        points += number(a.px(s.x[i]), "%.1f") + "," + number(a.py(s.y[i]), "%.1f") + " ";
        ++count;
      }
    out << "<polyline fill=\"none\" stroke-width=\"1.8\" stroke=\"" << series_colour(k)
        << "\" points=\"" << points << "\"/>";
    if (count <= 40)  // few points: mark each
      for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i)
        if (std::isfinite(s.x[i]) && std::isfinite(s.y[i]))
          out << "<circle r=\"2.5\" fill=\"" << series_colour(k) << "\" cx=\""
              << number(a.px(s.x[i]), "%.1f") << "\" cy=\"" << number(a.py(s.y[i]), "%.1f")
              << "\"/>";
  }
  draw_legend(out, names);
  out << "</svg>";
  return out.str();
}

std::string render_svg(const BarChart& chart) {
  Axes a{0, 1, 0, -INFINITY};
  for (const BarGroup& g : chart.groups) {
    double sum = 0;
    for (double v : g.values)
      if (std::isfinite(v)) {
        sum += chart.stacked ? v : 0;
        a.y1 = std::max(a.y1, chart.stacked ? sum : v);
      }
  }
  std::ostringstream out;
  open_svg(out, chart.title);
  if (!std::isfinite(a.y1) || chart.groups.empty()) {
    out << "<text x=\"" << kWidth / 2 << "\" y=\"" << kHeight / 2
        << "\" text-anchor=\"middle\">no values</text></svg>";
    return out.str();
  }
  if (std::isfinite(chart.y_max))
    a.y1 = chart.y_max;
  else
    a.y1 = a.y1 <= 0 ? 1 : a.y1 * 1.08;
  draw_y_axis(out, a, chart.y_label);
  const double plot_width = kWidth - kLeft - kRight;
  const double group_width = plot_width / static_cast<double>(chart.groups.size());
  const size_t bars = std::max<size_t>(1, chart.bar_names.size());
  for (size_t g = 0; g < chart.groups.size(); ++g) {
    const BarGroup& group = chart.groups[g];
    const double left = kLeft + group_width * static_cast<double>(g) + group_width * 0.1;
    const double inner = group_width * 0.8;
    double base = 0;
    for (size_t b = 0; b < group.values.size(); ++b) {
      const double v = group.values[b];
      if (!std::isfinite(v)) continue;
      const double x =
          chart.stacked ? left : left + inner * static_cast<double>(b) / static_cast<double>(bars);
      const double w = chart.stacked ? inner : inner / static_cast<double>(bars);
      const double top = a.py(base + v), bottom = a.py(base);
      out << "<rect x=\"" << number(x, "%.1f") << "\" y=\"" << number(top, "%.1f") << "\" width=\""
          << number(w, "%.1f") << "\" height=\"" << number(std::max(0.0, bottom - top), "%.1f")
          << "\" fill=\"" << series_colour(b) << "\"><title>" << escape_html(group.label) << " · "
          << escape_html(b < chart.bar_names.size() ? chart.bar_names[b] : "") << ": "
          << number(v, chart.value_format.c_str()) << "</title></rect>";
      if (chart.stacked) base += v;
    }
    out << "<text x=\"" << number(left + inner / 2, "%.1f") << "\" y=\"" << kHeight - kBottom + 16
        << "\" text-anchor=\"middle\">" << escape_html(group.label) << "</text>";
  }
  draw_legend(out, chart.bar_names);
  out << "</svg>";
  return out.str();
}

}  // namespace edgevln::report
