// Test-only front end for `convert` and `quantize` until the main CLI registers them.
#include <edgevln/edgevln.h>

#include <cstdio>

#include "cli/commands.h"

namespace edgevln::cli {
void add_convert_command(CLI::App& app);
void add_quantize_command(CLI::App& app);
int g_exit_status = 0;
}  // namespace edgevln::cli

int main(int argc, char** argv) {
  CLI::App app{"EdgeVLN convert/quantize (test tool)"};
  app.require_subcommand(1);
  edgevln::cli::add_convert_command(app);
  edgevln::cli::add_quantize_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return edgevln::cli::g_exit_status;
}
