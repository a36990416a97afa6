// An owned SQLite connection: closed when the owner goes (both COLMAP
// database classes hold one).
#pragma once

#include <memory>

struct sqlite3;

namespace viewsphere {

struct SqliteCloser {
  void operator()(sqlite3* db) const;  // sqlite3_close
};
using SqliteHandle = std::unique_ptr<sqlite3, SqliteCloser>;

}  // namespace viewsphere
