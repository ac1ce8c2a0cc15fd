#pragma once
// The whole `a3d` command line (local commands inspect/import and the server commands) as
// a function, so tests run it in-process against a fake server with their own streams and
// environment. a3d_main.cc only calls RunA3d.

#include <ostream>

#include "client/server_connection.h"

namespace a3d::client {

struct CliIo {
  std::ostream* out = nullptr;
  std::ostream* err = nullptr;
  bool err_is_tty = false;   // progress bars redraw in place
  GetEnvFn getenv;           // A3D_SERVER, A3D_TOKEN, A3D_TOKEN_FILE
};

// Parses argv and runs the command. Exit status: 0 success, 1 failure (the message names
// the file, record or id; gRPC errors as the server sent them), 2 usage error.
int RunA3d(int argc, const char* const* argv, const CliIo& io);

}  // namespace a3d::client
