// a3d: the Attention3D command line. Exit status: 0 success, 1 bad input or failure
// (the message names the file, line/record and field), 2 usage error. The commands live in
// client/a3d_cli.cc (local: inspect, import) and client/*_commands.cc (server commands).

#include <unistd.h>

#include <iostream>

#include "client/a3d_cli.h"
#include "core/util/logging.h"

int main(int argc, char** argv) {
  a3d::InitLoggingFromEnvironment();
  a3d::client::CliIo io;
  io.out = &std::cout;
  io.err = &std::cerr;
  io.err_is_tty = isatty(STDERR_FILENO) == 1;
  io.getenv = a3d::client::ProcessEnvironment();
  return a3d::client::RunA3d(argc, argv, io);
}
