// SCAFFOLD: replaced by the real command.
#include "ui/commands.h"

namespace viewsphere {

void AddCalibrateCommand(CLI::App* app, CommandContext* context) {
  CLI::App* cmd = app->add_subcommand("calibrate", "not yet implemented");
  cmd->callback([context] {
    context->exit_code = ReportError(Status(StatusCode::kUnavailable, "'calibrate' is not implemented yet"));
  });
}

}  // namespace viewsphere
