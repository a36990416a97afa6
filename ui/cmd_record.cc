// SCAFFOLD: replaced by the real command.
#include "ui/commands.h"

namespace viewsphere {

void AddRecordCommand(CLI::App* app, CommandContext* context) {
  CLI::App* cmd = app->add_subcommand("record", "not yet implemented");
  cmd->callback([context] {
    context->exit_code = ReportError(Status(StatusCode::kUnavailable, "'record' is not implemented yet"));
  });
}

}  // namespace viewsphere
