// SCAFFOLD: replaced by the real command.
#include "ui/commands.h"

namespace viewsphere {

void AddSessionCommand(CLI::App* app, CommandContext* context) {
  CLI::App* cmd = app->add_subcommand("session", "not yet implemented");
  cmd->callback([context] {
    context->exit_code = ReportError(Status(StatusCode::kUnavailable, "'session' is not implemented yet"));
  });
}

}  // namespace viewsphere
