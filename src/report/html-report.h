// `edgevln report RUN... --out report.html`: one self-contained HTML file (styles, script,
// charts and map images inline; nothing fetched) showing the runs report/run-reader.h reads.
// The page carries every figure it shows in a data-figure attribute too, so a test (or a
// script) can check the page against the run's files.
#pragma once

#include <string>
#include <vector>

namespace edgevln::report {

struct ReportOptions {
  int max_maps = 120;        // per run; the rest are counted, not embedded
  int max_rank_traces = 12;  // per run: corrected, then broken, then the first others
};

// The report of `paths` (each a run directory or file) as HTML.
std::string render_report(const std::vector<std::string>& paths, const ReportOptions& options);
// Renders and writes `out` atomically; prints each run's notes to stderr.
void write_report(const std::vector<std::string>& paths, const std::string& out,
                  const ReportOptions& options = {});

}  // namespace edgevln::report
