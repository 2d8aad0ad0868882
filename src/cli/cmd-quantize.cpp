#include <edgevln/edgevln.h>

#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>

#include "cli/commands.h"
#include "quant/quantize.h"

namespace edgevln::cli {

void add_quantize_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "quantize", "Re-encode an LLM GGUF's FFN (or other) weights: native ggml types or --fake");
  auto opts = std::make_shared<quant::QuantizeOptions>();
  auto type = std::make_shared<std::string>();
  auto policy = std::make_shared<std::string>("ffn");
  auto fake = std::make_shared<std::string>();
  auto rules = std::make_shared<std::vector<std::string>>();
  auto metadata = std::make_shared<std::vector<std::string>>();
  auto verbose = std::make_shared<bool>(false);
  cmd->add_option("input", opts->in_path, "LLM GGUF to read")->required();
  cmd->add_option("output", opts->out_path, "GGUF to write")->required();
  cmd->add_option("--type", *type,
                  "ggml type of the chosen tensors (q8_0, q4_0, iq4_nl, q2_k, ...)");
  cmd->add_option("--policy", *policy, "ffn (default) | all-linear | custom")
      ->capture_default_str();
  cmd->add_option("--tensor-type", *rules, "REGEX=TYPE override (first match wins), repeatable");
  cmd->add_option("--fake", *fake,
                  "round to a grid, store F16: int8, int4, nf4, int2 or a ggml type");
  cmd->add_option("--override-kv", *metadata,
                  "KEY=TYPE:VALUE (int, float, bool, str) set in the output, repeatable");
  cmd->add_option("--imatrix", opts->imatrix_path, "importance matrix (llama-imatrix output)");
  cmd->add_option("--threads", opts->threads, "threads (0 = all cores)");
  cmd->add_flag("--verbose", *verbose, "list every changed tensor");
  cmd->add_flag("--dry-run", opts->dry_run,
                "print the bytes per part the output would have (file size within its header's few "
                "bytes); write nothing");
  cmd->callback([opts, type, policy, fake, rules, metadata, verbose] {
    opts->policy = quant::parse_policy(*policy);
    if (!fake->empty()) {
      if (!type->empty()) throw Error("quantize: --type and --fake exclude each other");
      opts->fake = quant::parse_grid(*fake, "--fake");
    } else if (!type->empty()) {
      opts->type = quant::parse_weight_type(*type, "--type");
    } else if (opts->policy != quant::Policy::Custom) {
      throw Error("quantize: --type TYPE or --fake GRID is required");
    }
    for (const auto& rule : *rules) {
      const auto eq = rule.rfind('=');
      if (eq == std::string::npos || eq == 0 || eq + 1 == rule.size())
        throw Error("--tensor-type: expected REGEX=TYPE, got '" + rule + "'");
      opts->overrides.emplace_back(rule.substr(0, eq), rule.substr(eq + 1));
    }
    for (const auto& text : *metadata)
      opts->metadata.push_back(quant::parse_metadata_override(text));
    const auto start = std::chrono::steady_clock::now();
    const bool tty = isatty(fileno(stderr));
    const auto report =
        quant::quantize_file(*opts, [tty](const std::string& name, size_t done, size_t total) {
          if (tty) {
            std::fprintf(stderr, "\r[%zu/%zu] %-40s", done, total, name.c_str());
            if (done == total) std::fprintf(stderr, "\n");
          } else if (done == total || done % 100 == 0) {
            std::fprintf(stderr, "[%zu/%zu] %s\n", done, total, name.c_str());
          }
        });
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (*verbose)
      for (const auto& c : report.changed) std::printf("%s\n", c.c_str());
    std::printf("%-18s %14s %14s\n", "part", "bytes before", "bytes after");
    uint64_t before = 0, after = 0;
    for (const auto& [part, bytes] : report.parts) {
      std::printf("%-18s %14llu %14llu\n", part.c_str(),
                  static_cast<unsigned long long>(bytes.before),
                  static_cast<unsigned long long>(bytes.after));
      before += bytes.before;
      after += bytes.after;
    }
    std::printf("%-18s %14llu %14llu\n", "tensors", static_cast<unsigned long long>(before),
                static_cast<unsigned long long>(after));
    std::printf("%-18s %14llu %14llu  (%.2f GB -> %.2f GB)\n", "file",
                static_cast<unsigned long long>(report.file_before),
                static_cast<unsigned long long>(report.file_after),
                static_cast<double>(report.file_before) / 1e9,
                static_cast<double>(report.file_after) / 1e9);
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    std::printf("%zu tensors changed, %.1f s, peak RSS %.0f MB\n", report.tensors_changed, seconds,
                static_cast<double>(usage.ru_maxrss) / 1024.0);
  });
}

}  // namespace edgevln::cli
