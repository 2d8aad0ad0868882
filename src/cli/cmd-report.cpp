// `edgevln report`: one self-contained HTML page of runs (report/html-report.h).
#include <cstdio>

#include "cli/commands.h"
#include "report/html-report.h"

namespace edgevln::cli {

void add_report_command(CLI::App& app) {
  auto paths = std::make_shared<std::vector<std::string>>();
  auto out = std::make_shared<std::string>();
  auto options = std::make_shared<report::ReportOptions>();
  auto* cmd = app.add_subcommand(
      "report",
      "One offline HTML page of runs: eval/demo results, bench.json, training curves, rank traces");
  cmd->add_option("runs", *paths,
                  "run directories or files (results, bench.json, curve.jsonl, replay --ranks)")
      ->required();
  cmd->add_option("--out", *out, "the HTML file to write")->required();
  cmd->add_option("--max-maps", options->max_maps, "top-down maps embedded per run")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--max-rank-traces", options->max_rank_traces, "rank traces drawn per run")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->callback([paths, out, options] {
    report::write_report(*paths, *out, *options);
    std::printf("report: %s\n", out->c_str());
  });
}

}  // namespace edgevln::cli
