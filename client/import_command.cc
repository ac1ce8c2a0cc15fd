#include "client/import_command.h"

#include <fmt/format.h>

#include "core/capture/recording_io.h"
#include "core/importers/detect.h"
#include "core/util/status.h"

namespace a3d::cli {

absl::StatusOr<std::string> RunImport(const ImportCommandOptions& options) {
  ImportOptions import_options;
  import_options.video_path = options.video_path;
  A3D_ASSIGN_OR_RETURN(Recording recording, ImportRecording(options.path, options.format, import_options));
  A3D_RETURN_IF_ERROR(WriteNeutralRecording(recording, options.out,
                                            {.overwrite = options.overwrite, .copy_video = options.copy_video}));
  return fmt::format("wrote {} ({}): {} gaze samples, {} scene frames, {} streams, {} events to {}\n",
                     options.path.string(), recording.source_format, recording.gaze.size(),
                     recording.scene_video.frame_timestamps_ns.size(), recording.streams.size(),
                     recording.events.size(), options.out.string());
}

}  // namespace a3d::cli
