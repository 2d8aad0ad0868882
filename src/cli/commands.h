// The subcommands of the `edgevln` executable; each registers its flags and its action.
#pragma once

#include <CLI/CLI.hpp>

namespace edgevln::cli {

void add_synth_command(CLI::App& app);
void add_inspect_command(CLI::App& app);
void add_encode_command(CLI::App& app);
void add_turn_command(CLI::App& app);
void add_demo_command(CLI::App& app);
void add_eval_commands(CLI::App& app);  // episodes, eval, merge, compare, record
void add_run_command(CLI::App& app);
void add_convert_command(CLI::App& app);
void add_quantize_command(CLI::App& app);
void add_serve_command(CLI::App& app);
void add_bench_command(CLI::App& app);  // bench (and its hidden per-configuration child)
void add_train_backbone_command(CLI::App& app);
void add_whiten_vision_command(CLI::App& app);
void add_train_vision_command(CLI::App& app);
void add_stop_head_command(CLI::App& app);  // collect, train, tune, replay, init
void add_report_command(CLI::App& app);

// Set by a command whose run found problems it already reported (exit status 1).
extern int g_exit_status;

}  // namespace edgevln::cli
