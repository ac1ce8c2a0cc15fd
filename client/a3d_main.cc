// a3d: the Attention3D command line. Exit status: 0 success, 1 bad input or failure
// (the message names the file, line/record and field), 2 usage error.

#include <cstdio>
#include <iostream>

#include <CLI/CLI.hpp>

#include "absl/strings/str_join.h"
#include "client/import_command.h"
#include "client/inspect_command.h"
#include "core/importers/detect.h"
#include "core/util/logging.h"

namespace {

int Report(const char* command, const absl::StatusOr<std::string>& result) {
  if (!result.ok()) {
    std::cerr << "a3d " << command << ": error: " << result.status().message() << "\n";
    return 1;
  }
  std::cout << *result << std::flush;
  return 0;
}

std::string FormatHelp() {
  return "recording formats: auto, " + absl::StrJoin(a3d::RecordingFormatNames(), ", ") + "; scan layouts: scan";
}

}  // namespace

int main(int argc, char** argv) {
  a3d::InitLoggingFromEnvironment();
  CLI::App app{"Attention3D: map where people look onto a metric 3D model"};
  app.require_subcommand(1);

  a3d::cli::InspectOptions inspect;
  std::string inspect_video;
  CLI::App* inspect_cmd = app.add_subcommand("inspect", "Print what a scan folder or ETG recording holds");
  inspect_cmd->add_option("path", inspect.path, "Scan folder, recording folder or gaze file")->required();
  inspect_cmd->add_flag("--json", inspect.json, "Print JSON instead of text");
  inspect_cmd->add_option("--format", inspect.format, FormatHelp())->default_val("auto");
  inspect_cmd->add_option("--video", inspect_video, "Scene video to use with the gaze data");
  inspect_cmd->add_flag("--decode-video", inspect.decode_video,
                        "Decode every video frame (exact count; slower on long videos)");

  a3d::cli::ImportCommandOptions import;
  std::string import_video;
  bool no_copy = false;
  CLI::App* import_cmd = app.add_subcommand("import", "Convert a device recording into the neutral format");
  import_cmd->add_option("path", import.path, "Recording folder or gaze file")->required();
  import_cmd->add_option("--out", import.out, "Output folder (must not exist unless --overwrite)")->required();
  import_cmd->add_option("--format", import.format, FormatHelp())->default_val("auto");
  import_cmd->add_option("--video", import_video, "Scene video to use with the gaze data");
  import_cmd->add_flag("--overwrite", import.overwrite, "Replace an existing output folder");
  import_cmd->add_flag("--no-copy-video", no_copy, "Reference the scene video instead of copying it");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    return app.exit(error) == 0 ? 0 : 2;
  }
  if (inspect_cmd->parsed()) {
    if (!inspect_video.empty()) inspect.video_path = inspect_video;
    return Report("inspect", a3d::cli::RunInspect(inspect));
  }
  if (!import_video.empty()) import.video_path = import_video;
  import.copy_video = !no_copy;
  return Report("import", a3d::cli::RunImport(import));
}
