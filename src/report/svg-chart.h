// Charts as inline SVG for the HTML report: no script, no external file, so a report opens
// offline in any browser. Text in the charts is escaped here; callers pass plain strings.
#pragma once

#include <limits>
#include <string>
#include <vector>

namespace edgevln::report {

struct Series {
  std::string name;
  std::vector<double> x, y;  // same length; non-finite points are left out
};

struct LineChart {
  std::string title, x_label, y_label;
  std::vector<Series> series;
  // Vertical markers (e.g. where a stop head's trigger fired) and a horizontal one (its
  // threshold); NaN: none.
  std::vector<double> x_markers;
  double y_marker = std::numeric_limits<double>::quiet_NaN();
};

struct BarGroup {
  std::string label;
  std::vector<double> values;  // one per bar name; NaN: no bar
};

struct BarChart {
  std::string title, y_label;
  std::vector<std::string> bar_names;  // the legend
  std::vector<BarGroup> groups;
  bool stacked = false;                                     // stacked: the values of a group add up
  double y_max = std::numeric_limits<double>::quiet_NaN();  // NaN: from the values
  std::string value_format = "%.1f";
};

std::string render_svg(const LineChart& chart);
std::string render_svg(const BarChart& chart);

// The colour of series k (a fixed palette, so one series has one colour in every chart).
const char* series_colour(size_t k);
std::string escape_html(const std::string& text);

}  // namespace edgevln::report
