#include <edgevln/edgevln.h>

#include <cstdio>

#include "cli/commands.h"

int edgevln::cli::g_exit_status = 0;

int main(int argc, char** argv) {
  CLI::App app{"EdgeVLN: StreamVLN-class vision-language navigation on llama.cpp"};
  app.require_subcommand(1);
  edgevln::cli::add_synth_command(app);
  edgevln::cli::add_inspect_command(app);
  edgevln::cli::add_encode_command(app);
  edgevln::cli::add_turn_command(app);
  edgevln::cli::add_demo_command(app);
  edgevln::cli::add_eval_commands(app);
  edgevln::cli::add_run_command(app);
  edgevln::cli::add_convert_command(app);
  edgevln::cli::add_quantize_command(app);
  edgevln::cli::add_serve_command(app);
  edgevln::cli::add_bench_command(app);
  edgevln::cli::add_train_backbone_command(app);
  edgevln::cli::add_whiten_vision_command(app);
  edgevln::cli::add_train_vision_command(app);
  edgevln::cli::add_stop_head_command(app);
  edgevln::cli::add_report_command(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help
    // A usage error: exit status 2, as getopt-style tools do, and the same "error: " line as
    // every other failure.
    std::fprintf(stderr, "error: %s\nRun with --help for more information.\n", e.what());
    return 2;
  } catch (const edgevln::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return edgevln::cli::g_exit_status;
}
