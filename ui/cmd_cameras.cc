// SCAFFOLD: replaced by the real command.
#include "ui/commands.h"

namespace viewsphere {

void AddCamerasCommand(CLI::App* app, CommandContext* context) {
  CLI::App* cmd = app->add_subcommand("cameras", "not yet implemented");
  cmd->callback([context] {
    context->exit_code = ReportError(Status(StatusCode::kUnavailable, "'cameras' is not implemented yet"));
  });
}

}  // namespace viewsphere
