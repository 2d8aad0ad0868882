#include "report/html-report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "common/atomic-file.h"
#include "common/strings.h"
#include "edgevln/edgevln.h"
#include "eval/gzip-file.h"
#include "report/run-reader.h"
#include "report/svg-chart.h"
#include "telemetry/phase-timer.h"

namespace edgevln::report {
namespace {

using nlohmann::json;

// Path-length bands of the SR/OSR chart, metres of geodesic distance from start to goal.
constexpr double kBandEdges[] = {0, 5, 7.5, 10, 12.5, 1e9};

std::string fixed(double v, int decimals) {
  if (!std::isfinite(v)) return "–";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, v);
  return buffer;
}

std::string base64(const std::string& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (size_t i = 0; i < bytes.size(); i += 3) {
    const size_t n = std::min<size_t>(3, bytes.size() - i);
    uint32_t v = 0;
    for (size_t k = 0; k < 3; ++k)
      v = v << 8 | (k < n ? static_cast<unsigned char>(bytes[i + k]) : 0u);
    for (size_t k = 0; k < 4; ++k) out += k <= n ? kAlphabet[(v >> (18 - 6 * k)) & 63] : '=';
  }
  return out;
}

// A figure the page shows, with its key for checks: <td data-figure="run1.sr">4.73</td>.
std::string figure_cell(const std::string& key, const std::string& shown) {
  return "<td data-figure=\"" + escape_html(key) + "\">" + escape_html(shown) + "</td>";
}

std::string cell(const std::string& text) {
  return "<td>" + escape_html(text) + "</td>";
}

struct Page {
  std::ostringstream body;
  std::ostringstream toc;
  void section(const std::string& id, const std::string& title, int level = 2) {
    body << "<h" << level << " id=\"" << id << "\">" << escape_html(title) << "</h" << level
         << ">\n";
    toc << "<li class=\"toc" << level << "\"><a href=\"#" << id << "\">" << escape_html(title)
        << "</a></li>";
  }
};

double collisions_per_episode(const EvalRun& e) {
  if (e.results.empty()) return NAN;
  double sum = 0;
  for (const auto& r : e.results) sum += r.collisions;
  return sum / static_cast<double>(e.results.size());
}

void overview(Page& page, const std::vector<Run>& runs) {
  page.section("overview", "Runs");
  page.body << "<table class=\"summary\"><thead><tr><th>run</th><th>path</th><th>contents</th>"
               "<th>agent</th><th>episodes</th><th>SR %</th><th>OSR %</th><th>SPL %</th>"
               "<th>NE m</th><th>TL m</th><th>nDTW %</th><th>collisions / ep.</th>"
               "<th>steps / ep.</th></tr></thead><tbody>\n";
  for (size_t i = 0; i < runs.size(); ++i) {
    const Run& run = runs[i];
    const std::string key = "run" + std::to_string(i + 1);
    std::vector<std::string> contents;
    if (run.eval) contents.push_back("episodes");
    if (!run.latency.empty()) contents.push_back("latency");
    if (run.bench) contents.push_back("bench");
    if (!run.curves.empty()) contents.push_back("training curve");
    if (!run.ranks.empty()) contents.push_back("rank traces");
    std::string what;
    for (const auto& c : contents) what += (what.empty() ? "" : ", ") + c;
    page.body << "<tr><td><a href=\"#" << key << "\">" << key << "</a></td>" << cell(run.path)
              << cell(what.empty() ? "nothing readable" : what);
    if (run.eval) {
      const eval::EvalSummary& s = run.eval->summary;
      page.body << cell(s.agent) << figure_cell(key + ".episodes", std::to_string(s.episodes))
                << figure_cell(key + ".sr", fixed(100 * s.success, 2))
                << figure_cell(key + ".osr", fixed(100 * s.oracle_success, 2))
                << figure_cell(key + ".spl", fixed(100 * s.spl, 2))
                << figure_cell(key + ".ne", fixed(s.ne, 2))
                << figure_cell(key + ".tl", fixed(s.tl, 2))
                << figure_cell(key + ".ndtw", fixed(100 * s.ndtw, 2))
                << figure_cell(key + ".collisions", fixed(collisions_per_episode(*run.eval), 1))
                << figure_cell(key + ".steps", fixed(s.steps, 1));
    } else {
      page.body << "<td colspan=\"10\"></td>";
    }
    page.body << "</tr>\n";
  }
  page.body << "</tbody></table>\n";
}

void comparisons(Page& page, const std::vector<Run>& runs) {
  std::vector<size_t> evals;
  for (size_t i = 0; i < runs.size(); ++i)
    if (runs[i].eval && !runs[i].eval->results.empty()) evals.push_back(i);
  if (evals.size() < 2) return;
  page.section("comparisons", "Run against run");
  page.body << "<p>Each run against the first with episodes (run" << evals.front() + 1
            << "), over the episodes both hold. Gained: solved by the run and not by run"
            << evals.front() + 1 << "; lost: the reverse. p: the exact McNemar test.</p>\n"
            << "<table><thead><tr><th>run</th><th>common episodes</th><th>SR % (run"
            << evals.front() + 1
            << ")</th><th>SR % (run)</th><th>gained</th><th>lost</th>"
               "<th>McNemar p</th><th>same actions</th></tr></thead><tbody>\n";
  const Run& base = runs[evals.front()];
  for (size_t k = 1; k < evals.size(); ++k) {
    const Run& run = runs[evals[k]];
    const std::string key =
        "run" + std::to_string(evals[k] + 1) + ".vs_run" + std::to_string(evals.front() + 1);
    const eval::CompareReport c = eval::compare_results(base.eval->results, run.eval->results);
    page.body << "<tr>" << cell("run" + std::to_string(evals[k] + 1))
              << figure_cell(key + ".common", std::to_string(c.common))
              << figure_cell(key + ".sr_base", fixed(100 * c.summary_a.success, 2))
              << figure_cell(key + ".sr", fixed(100 * c.summary_b.success, 2))
              << figure_cell(key + ".gained", std::to_string(c.only_b.size()))
              << figure_cell(key + ".lost", std::to_string(c.only_a.size()))
              << figure_cell(key + ".p", fixed(c.mcnemar_p, 3))
              << figure_cell(key + ".same_actions", std::to_string(c.same_actions)) << "</tr>\n";
  }
  page.body << "</tbody></table>\n";
}

void by_path_length(Page& page, const EvalRun& e) {
  constexpr size_t kBands = sizeof kBandEdges / sizeof *kBandEdges - 1;
  std::vector<int> n(kBands, 0), sr(kBands, 0), osr(kBands, 0);
  for (const auto& r : e.results)
    for (size_t b = 0; b < kBands; ++b)
      if (r.geodesic_distance >= kBandEdges[b] && r.geodesic_distance < kBandEdges[b + 1]) {
        ++n[b];
        sr[b] += r.success;
        osr[b] += r.os;
      }
  BarChart chart;
  chart.title = "SR and OSR by path length (geodesic distance start → goal)";
  chart.y_label = "% of the band's episodes";
  chart.y_max = 100;
  chart.bar_names = {"SR", "OSR"};
  for (size_t b = 0; b < kBands; ++b) {
    if (n[b] == 0) continue;
    const std::string label =
        (b + 1 == kBands ? "≥ " + fixed(kBandEdges[b], 1)
                         : fixed(kBandEdges[b], 1) + "–" + fixed(kBandEdges[b + 1], 1)) +
        " m (" + std::to_string(n[b]) + ")";
    chart.groups.push_back({label, {100.0 * sr[b] / n[b], 100.0 * osr[b] / n[b]}});
  }
  page.body << "<div class=\"figure\">" << render_svg(chart) << "</div>\n";
}

std::string action_string(const std::vector<int>& actions) {
  static const char* kGlyph[] = {"S", "↑", "←", "→"};
  std::string out;
  for (int a : actions) out += a >= 0 && a < 4 ? kGlyph[a] : "?";
  return out;
}

void episode_table(Page& page, const EvalRun& e, const std::string& key) {
  const std::string table = key + "-episode-table";
  page.body << "<p><input type=\"search\" class=\"filter\" data-table=\"" << table
            << "\" placeholder=\"filter episodes (id, scene, instruction, yes/no)\"> "
               "<span class=\"count\" data-count-for=\""
            << table << "\"></span> Click a column to sort.</p>\n"
            << "<div class=\"scroll\"><table class=\"episodes sortable\" id=\"" << table
            << "\"><thead><tr><th>episode</th><th>scene</th><th>success</th>"
               "<th>oracle</th><th>SPL</th><th>NE m</th><th>TL m</th><th>path m</th>"
               "<th>nDTW</th><th>steps</th><th>collisions</th><th>STOP</th><th>wall s</th>"
               "<th>instruction</th><th>actions</th></tr></thead><tbody>\n";
  for (const auto& r : e.results) {
    const std::string ep = key + ".episode." + std::to_string(r.episode_id);
    page.body << "<tr>" << cell(std::to_string(r.episode_id)) << cell(r.scene_id)
              << figure_cell(ep + ".success", r.success ? "yes" : "no") << cell(r.os ? "yes" : "no")
              << cell(fixed(r.spl, 3)) << figure_cell(ep + ".ne", fixed(r.ne, 2))
              << cell(fixed(r.tl, 2)) << cell(fixed(r.geodesic_distance, 2))
              << cell(fixed(r.ndtw, 3)) << figure_cell(ep + ".steps", std::to_string(r.steps))
              << cell(std::to_string(r.collisions)) << cell(r.stop_called ? "yes" : "no")
              << cell(fixed(r.wall_s, 2)) << "<td class=\"text\">"
              << escape_html(r.episode_instruction) << "</td><td class=\"actions\">"
              << escape_html(action_string(r.actions)) << "</td></tr>\n";
  }
  page.body << "</tbody></table></div>\n";
}

void maps(Page& page, const EvalRun& e, const ReportOptions& options) {
  if (e.maps.empty()) return;
  page.body << "<p>Top-down maps (click to enlarge): the start, the goal's success circle, the "
               "reference path and the agent's trajectory.</p><div class=\"maps\">\n";
  int shown = 0;
  for (const auto& r : e.results) {
    const auto it = e.maps.find(r.episode_id);
    if (it == e.maps.end()) continue;
    if (shown == options.max_maps) break;
    std::string png;
    try {
      png = eval::read_maybe_gzip(it->second);
    } catch (const std::exception&) {
      continue;
    }
    ++shown;
    const std::string caption = "episode " + std::to_string(r.episode_id) + " · " +
                                (r.success ? "success" : "failure") + " · NE " + fixed(r.ne, 2) +
                                " m";
    page.body << "<figure class=\"map\"><img loading=\"lazy\" alt=\"" << escape_html(caption)
              << "\" src=\"data:image/png;base64," << base64(png) << "\"><figcaption>"
              << escape_html(caption) << "</figcaption></figure>\n";
  }
  page.body << "</div>\n";
  if (static_cast<int>(e.maps.size()) > shown)
    page.body << "<p class=\"note\">" << e.maps.size() - static_cast<size_t>(shown)
              << " more maps in the run's maps/ folder (--max-maps " << options.max_maps
              << ").</p>\n";
}

void latency(Page& page, const Run& run, const std::string& key) {
  BarChart chart;
  chart.title = "Mean time per step by phase (all steps)";
  chart.y_label = "ms per step";
  chart.stacked = true;
  chart.value_format = "%.3f ms";
  for (telemetry::Phase p : telemetry::kAllPhases)
    chart.bar_names.push_back(telemetry::phase_name(p));
  chart.bar_names.push_back("untimed");
  page.body << "<table><thead><tr><th>configuration</th><th>category</th><th>steps</th>";
  for (const auto& name : chart.bar_names) page.body << "<th>" << escape_html(name) << " ms</th>";
  page.body << "<th>total ms</th></tr></thead><tbody>\n";
  for (size_t t = 0; t < run.latency.size(); ++t) {
    const LatencyTable& table = run.latency[t];
    const auto& all = table.categories[0];
    std::vector<double> values(all.phase_ms.begin(), all.phase_ms.end());
    values.push_back(all.untimed_ms);
    chart.groups.push_back({table.label, values});
    for (size_t c = 0; c < bench::kCategoryCount; ++c) {
      const auto& m = table.categories[c];
      if (m.steps == 0) continue;
      const std::string k = key + ".latency." + table.label + "." + bench::kCategoryNames[c];
      page.body << "<tr>" << cell(table.label) << cell(bench::kCategoryNames[c])
                << cell(std::to_string(m.steps));
      for (double ms : m.phase_ms) page.body << cell(fixed(ms, 3));
      page.body << cell(fixed(m.untimed_ms, 3))
                << figure_cell(k + ".total_ms", fixed(m.total_ms, 3)) << "</tr>\n";
    }
  }
  page.body << "</tbody></table>\n<div class=\"figure\">" << render_svg(chart) << "</div>\n";
}

std::string optional_number(const json& j, const char* field, double scale, int decimals) {
  if (!j.contains(field) || !j[field].is_number()) return "absent";
  return fixed(j[field].get<double>() * scale, decimals);
}

void bench_table(Page& page, const json& bench, const std::string& key) {
  page.body << "<p>" << escape_html(bench.value("frames", "")) << ": "
            << bench.value("frame_count", 0) << " frames, " << bench.value("repeats", 0)
            << " repeat(s) per configuration.</p>\n<table><thead><tr><th>configuration</th>"
               "<th>size MB</th><th>peak RSS MB</th><th>ms / step</th><th>min–max ms</th>"
               "<th>power W</th><th>J / step</th><th>power mode</th><th>same actions</th>"
               "</tr></thead><tbody>\n";
  int k = 0;
  for (const json& c : bench.at("configs")) {
    ++k;
    const std::string label = c.value("config", "");
    const double step_ms = c.at("latency").at("all").value("total_ms", NAN);
    std::string mode = "unknown";
    if (c.contains("power_mode") && c["power_mode"].is_object())
      mode = c["power_mode"].value("name", "unknown");
    page.body << "<tr>" << cell(label) << cell(optional_number(c, "size_bytes", 1e-6, 1))
              << cell(optional_number(c, "peak_rss_bytes", 1e-6, 1))
              << figure_cell(key + ".bench." + std::to_string(k) + ".step_ms", fixed(step_ms, 2))
              << cell(optional_number(c, "step_ms_min", 1, 2) + "–" +
                      optional_number(c, "step_ms_max", 1, 2))
              << cell(optional_number(c, "mean_power_w", 1, 2))
              << cell(optional_number(c, "energy_per_step_j", 1, 3)) << cell(mode)
              << cell(c.value("actions_consistent", false) ? "yes" : "no") << "</tr>\n";
  }
  page.body << "</tbody></table>\n";
}

// Every number in a curve line, nested objects flattened with dots ("val.surface.accuracy").
void flatten(const json& j, const std::string& prefix, std::map<std::string, double>* out) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string name = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (it->is_object())
      flatten(*it, name, out);
    else if (it->is_number() && !it->is_boolean())
      (*out)[name] = it->get<double>();
  }
}

void curves(Page& page, const Run& run, const std::string& key) {
  for (const Curve& curve : run.curves) {
    // x: the line's "step" where it has one, else the evaluation's ordinal.
    std::map<std::string, Series> series;
    int ordinal = 0;
    bool stepped = false;
    for (const json& line : curve.lines) {
      if (!line.is_object()) continue;
      std::map<std::string, double> values;
      flatten(line, "", &values);
      ++ordinal;
      const bool has_step = values.count("step") > 0;
      stepped |= has_step;
      const double x = has_step ? values["step"] : ordinal;
      for (const auto& [name, v] : values) {
        Series& s = series[name];
        s.name = name;
        s.x.push_back(x);
        s.y.push_back(v);
      }
    }
    LineChart loss, accuracy;
    loss.title = "Loss: " + curve.path;
    accuracy.title = "Accuracy and closed-loop rates: " + curve.path;
    loss.x_label = accuracy.x_label = stepped ? "step" : "evaluation";
    loss.y_label = "loss";
    accuracy.y_label = "fraction";
    for (const auto& [name, s] : series) {
      if (ends_with(name, "loss")) loss.series.push_back(s);
      if (ends_with(name, "accuracy") || ends_with(name, ".sr") || ends_with(name, ".osr"))
        accuracy.series.push_back(s);
    }
    page.body << "<p>" << curve.lines.size() << " evaluations in " << escape_html(curve.path)
              << "; last line: <code data-figure=\"" << key << ".curve.last\">"
              << escape_html(curve.lines.back().dump()) << "</code></p>\n";
    if (!loss.series.empty()) page.body << "<div class=\"figure\">" << render_svg(loss) << "</div>";
    if (!accuracy.series.empty())
      page.body << "<div class=\"figure\">" << render_svg(accuracy) << "</div>";
    page.body << "\n";
  }
}

void rank_traces(Page& page, const Run& run, const ReportOptions& options) {
  std::vector<const RankTrace*> order;
  for (const auto& t : run.ranks)
    if (t.success && !t.success_without_head) order.push_back(&t);  // corrected
  for (const auto& t : run.ranks)
    if (!t.success && t.success_without_head) order.push_back(&t);  // broken
  for (const auto& t : run.ranks)
    if (t.success == t.success_without_head) order.push_back(&t);
  int corrected = 0, broken = 0, fired = 0;
  for (const auto& t : run.ranks) {
    corrected += t.success && !t.success_without_head;
    broken += !t.success && t.success_without_head;
    fired += t.fired_decision >= 0;
  }
  page.body << "<p>" << run.ranks.size() << " episodes; the trigger fired in " << fired
            << "; corrected " << corrected << ", broken " << broken
            << ". Each chart: the head's rank at each decision (step) and the distance to the "
               "goal; the vertical line is where the trigger fired.</p><div class=\"traces\">\n";
  for (size_t k = 0; k < order.size() && static_cast<int>(k) < options.max_rank_traces; ++k) {
    const RankTrace& t = *order[k];
    LineChart chart;
    chart.title = "episode " + std::to_string(t.episode_id) +
                  (t.success && !t.success_without_head   ? " (corrected)"
                   : !t.success && t.success_without_head ? " (broken)"
                                                          : "");
    chart.x_label = "step";
    chart.y_label = "rank / distance ÷ 10 m";
    Series rank{"rank", {}, {}}, distance{"distance / 10 m", {}, {}};
    for (size_t i = 0; i < t.ranks.size() && i < t.decision_steps.size(); ++i) {
      rank.x.push_back(t.decision_steps[i]);
      rank.y.push_back(t.ranks[i]);
      if (i < t.distances.size()) {
        distance.x.push_back(t.decision_steps[i]);
        distance.y.push_back(t.distances[i] / 10.0);
      }
    }
    chart.series = {rank, distance};
    if (t.fired_decision >= 0 && static_cast<size_t>(t.fired_decision) < t.decision_steps.size())
      chart.x_markers.push_back(t.decision_steps[static_cast<size_t>(t.fired_decision)]);
    page.body << "<div class=\"figure\">" << render_svg(chart) << "</div>\n";
  }
  page.body << "</div>\n";
}

void run_parts(Page& page, const Run& run, const std::string& key, const ReportOptions& options) {
  if (run.eval) {
    if (run.eval->results.empty()) {
      page.body << "<p class=\"note\">no episode has a result yet</p>\n";
    } else {
      page.section(key + "-length", "Success by path length", 3);
      by_path_length(page, *run.eval);
      page.section(key + "-episodes", "Episodes", 3);
      episode_table(page, *run.eval, key);
      if (!run.eval->maps.empty()) {
        page.section(key + "-maps", "Maps", 3);
        maps(page, *run.eval, options);
      }
    }
  }
  if (run.bench) {
    page.section(key + "-bench", "Bench configurations", 3);
    bench_table(page, *run.bench, key);
  }
  if (!run.latency.empty()) {
    page.section(key + "-latency", "Latency by phase", 3);
    latency(page, run, key);
  }
  if (!run.curves.empty()) {
    page.section(key + "-curves", "Learning curves", 3);
    curves(page, run, key);
  }
  if (!run.ranks.empty()) {
    page.section(key + "-ranks", "Stop-head rank traces", 3);
    rank_traces(page, run, options);
  }
}

// A run whose files hold something the renderer cannot show (a field of another type) gets
// a note in place of its sections, and the rest of the report is still written.
void run_section(Page& page, const Run& run, size_t index, const ReportOptions& options) {
  const std::string key = "run" + std::to_string(index + 1);
  page.section(key, key + ": " + run.path);
  Page part;
  std::vector<std::string> notes = run.notes;
  try {
    run_parts(part, run, key, options);
  } catch (const std::exception& e) {
    part.body.str("");
    part.toc.str("");
    notes.push_back(std::string("cannot be shown: ") + e.what());
  }
  for (const std::string& note : notes)
    page.body << "<p class=\"note\" data-note=\"" << key << "\">" << escape_html(note) << "</p>\n";
  page.body << part.body.str();
  page.toc << part.toc.str();
}

constexpr const char* kStyle = R"css(
body{font:14px/1.45 system-ui,sans-serif;margin:0;color:#222;background:#fafafa}
header{background:#263238;color:#fff;padding:12px 24px}header h1{margin:0;font-size:20px}
nav{position:fixed;top:56px;left:0;width:220px;bottom:0;overflow:auto;padding:8px 12px;
border-right:1px solid #ddd;background:#fff;font-size:13px}nav ul{list-style:none;padding:0;margin:0}
nav li.toc3{padding-left:14px}main{margin-left:250px;padding:8px 24px 48px}
table{border-collapse:collapse;margin:8px 0;background:#fff}th,td{border:1px solid #ddd;
padding:3px 7px;text-align:right;white-space:nowrap}th{background:#eceff1;cursor:default}
table.sortable th{cursor:pointer}th.asc::after{content:" ▲"}th.desc::after{content:" ▼"}
td.text{text-align:left;white-space:normal;min-width:280px;max-width:520px}
td.actions{text-align:left;font-family:monospace;max-width:260px;overflow:hidden;
text-overflow:ellipsis}.scroll{max-height:520px;overflow:auto;border:1px solid #ddd}
.note{background:#fff3e0;border-left:4px solid #fb8c00;padding:6px 10px}
.figure{display:inline-block;margin:6px 12px 6px 0;background:#fff;border:1px solid #ddd}
svg.chart text{font-size:11px;fill:#333}svg.chart .chart-title{font-size:13px;font-weight:600}
svg.chart .grid{stroke:#e0e0e0}svg.chart .marker{stroke:#000;stroke-dasharray:4 3}
.maps{display:flex;flex-wrap:wrap;gap:8px}figure.map{margin:0;background:#fff;border:1px solid #ddd;
padding:4px;width:170px}figure.map img{width:160px;cursor:zoom-in;image-rendering:pixelated}
figure.map figcaption{font-size:11px}#lightbox{display:none;position:fixed;inset:0;
background:rgba(0,0,0,.8);align-items:center;justify-content:center;cursor:zoom-out}
#lightbox img{max-width:92vw;max-height:92vh;background:#fff;image-rendering:pixelated}
code{font-size:12px;word-break:break-all}
)css";

// Sorting and filtering of the episode tables, and the map lightbox; no network, no library.
constexpr const char* kScript = R"js(
(function(){
function cellValue(row,i){var t=row.cells[i].textContent.trim();var n=parseFloat(t);
return isNaN(n)||!/^-?[0-9.]/.test(t)?t.toLowerCase():n;}
document.querySelectorAll('table.sortable').forEach(function(table){
 var heads=table.tHead.rows[0].cells;
 Array.prototype.forEach.call(heads,function(th,i){th.addEventListener('click',function(){
  var asc=!th.classList.contains('asc');
  Array.prototype.forEach.call(heads,function(h){h.classList.remove('asc','desc');});
  th.classList.add(asc?'asc':'desc');
  var body=table.tBodies[0];var rows=Array.prototype.slice.call(body.rows);
  rows.sort(function(a,b){var x=cellValue(a,i),y=cellValue(b,i);
   var order=(typeof x!==typeof y)?(typeof x==='number'?-1:1):(x<y?-1:x>y?1:0);
   return order*(asc?1:-1);});
  rows.forEach(function(r){body.appendChild(r);});});});});
function count(id){var t=document.getElementById(id);var shown=0;
 Array.prototype.forEach.call(t.tBodies[0].rows,function(r){if(r.style.display!=='none')shown++;});
 document.querySelectorAll('[data-count-for="'+id+'"]').forEach(function(s){
  s.textContent=shown+' of '+t.tBodies[0].rows.length+' episodes';});}
document.querySelectorAll('input.filter').forEach(function(input){
 var id=input.getAttribute('data-table');count(id);
 input.addEventListener('input',function(){var words=input.value.toLowerCase().split(/\s+/)
  .filter(function(w){return w;});
  Array.prototype.forEach.call(document.getElementById(id).tBodies[0].rows,function(r){
   var text=r.textContent.toLowerCase();
   r.style.display=words.every(function(w){return text.indexOf(w)>=0;})?'':'none';});
  count(id);});});
var box=document.getElementById('lightbox');var big=box.querySelector('img');
document.querySelectorAll('figure.map img').forEach(function(img){
 img.addEventListener('click',function(){big.src=img.src;big.alt=img.alt;box.style.display='flex';});});
box.addEventListener('click',function(){box.style.display='none';big.removeAttribute('src');});
document.body.setAttribute('data-ready','1');
})();
)js";

std::string render(const std::vector<Run>& runs, const ReportOptions& options) {
  Page page;
  overview(page, runs);
  comparisons(page, runs);
  for (size_t i = 0; i < runs.size(); ++i) run_section(page, runs[i], i, options);
  std::ostringstream html;
  html << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
          "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src "
          "data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'\">"
          "<title>EdgeVLN report</title><style>"
       << kStyle << "</style></head><body><header><h1>EdgeVLN report</h1></header><nav><ul>"
       << page.toc.str() << "</ul></nav><main>\n"
       << page.body.str() << "</main><div id=\"lightbox\"><img alt=\"\"></div><script>" << kScript
       << "</script></body></html>\n";
  return html.str();
}

std::vector<Run> read_runs(const std::vector<std::string>& paths) {
  if (paths.empty()) throw Error("report: expected at least one run directory or file");
  std::vector<Run> runs;
  for (const std::string& p : paths) runs.push_back(read_run(p));
  return runs;
}

}  // namespace

std::string render_report(const std::vector<std::string>& paths, const ReportOptions& options) {
  return render(read_runs(paths), options);
}

void write_report(const std::vector<std::string>& paths, const std::string& out,
                  const ReportOptions& options) {
  const std::vector<Run> runs = read_runs(paths);
  for (const Run& run : runs)
    for (const std::string& note : run.notes)
      std::fprintf(stderr, "report: %s: %s\n", run.path.c_str(), note.c_str());
  write_file_atomic(out, render(runs, options));
}

}  // namespace edgevln::report
