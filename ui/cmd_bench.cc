// SCAFFOLD: replaced by the real command.
#include "ui/commands.h"

namespace viewsphere {

void AddBenchCommand(CLI::App* app, CommandContext* context) {
  CLI::App* cmd = app->add_subcommand("bench", "not yet implemented");
  cmd->callback([context] {
    context->exit_code = ReportError(Status(StatusCode::kUnavailable, "'bench' is not implemented yet"));
  });
}

}  // namespace viewsphere
