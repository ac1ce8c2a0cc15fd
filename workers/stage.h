#pragma once
// Stages: one per job type. A stage is a pure function of files: it reads the job's input
// folder and writes its outputs into an empty output folder, reporting progress and
// honouring cancellation through a3d::Progress. The same code runs under the lease loop
// (lease_loop.h, inputs downloaded from the server) and locally (`a3d-worker run`).
//
// Errors: bad input (InvalidArgument, NotFound, DataLoss, FailedPrecondition, OutOfRange,
// Unimplemented) fails the job at once with the status message as the reason; anything
// else (Internal, ResourceExhausted, Unavailable, ...) is retried on another attempt.

#include <chrono>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/util/progress.h"

namespace a3d::workers {

struct StageContext {
  std::filesystem::path input_dir;   // read only
  std::filesystem::path output_dir;  // exists and is empty; everything the stage writes goes here
  // Job parameters as a JSON object. Values may arrive as strings (`--param k=v`) or as JSON
  // numbers and booleans (the job's google.protobuf.Struct); the Parameter* helpers take both.
  nlohmann::json parameters = nlohmann::json::object();
  // What the job is about, when known: "scan", "recording", "study"; empty: find out.
  std::string subject_kind;
  Progress progress;
  // Single-file inputs besides the input folder (name -> local file), e.g. the model
  // trajectory the server passes to fuse-mesh as input "trajectory".
  std::map<std::string, std::filesystem::path> input_files;
};

struct StageResult {
  nlohmann::json summary = nlohmann::json::object();  // becomes the job's result_summary
  // (output name, file path relative to output_dir), in a stable order.
  std::vector<std::pair<std::string, std::filesystem::path>> outputs;
  std::string headline;  // one line saying what came out, for logs and `a3d-worker run`
};

using StageFn = std::function<absl::StatusOr<StageResult>(const StageContext&)>;

struct StageInfo {
  std::string name;         // the job type
  std::string description;  // one line for `a3d-worker stages`
  StageFn run;
};

// Every stage this build has, in pipeline order. Adding a stage is one entry in stage.cc
// (and one in pipeline.cc for `run all`).
const std::vector<StageInfo>& Stages();
std::vector<std::string> StageNames();

// Runs stage `type` after checking the folders exist; InvalidArgument for an unknown type.
absl::StatusOr<StageResult> RunStage(std::string_view type, const StageContext& context);

// True for the codes that mean the input is bad (retrying cannot help).
bool IsBadInput(const absl::Status& status);

// Parameter access: InvalidArgument naming the key when a value has the wrong type.
absl::StatusOr<std::string> StringParameter(const nlohmann::json& parameters, const std::string& key,
                                            const std::string& default_value);
absl::StatusOr<int64_t> IntParameter(const nlohmann::json& parameters, const std::string& key,
                                     int64_t default_value);
absl::StatusOr<bool> BoolParameter(const nlohmann::json& parameters, const std::string& key, bool default_value);
// Numbers (JSON or text) within [min_value, max_value]; InvalidArgument naming the key and
// the bounds otherwise.
absl::StatusOr<int> IntParameterIn(const nlohmann::json& parameters, const std::string& key, int default_value,
                                   int min_value, int max_value);
absl::StatusOr<double> DoubleParameterIn(const nlohmann::json& parameters, const std::string& key,
                                         double default_value, double min_value, double max_value);

// An input a stage takes either from the job (`input_files[name]`, which the server fills)
// or from a path parameter (relative to the input folder, or absolute), in that order.
struct StageInput {
  std::filesystem::path path;
  std::string description;  // "job input 'model'" or the path, for reports and errors
};
std::optional<StageInput> FindStageInput(const StageContext& context, const std::string& name,
                                         const std::string& path_parameter);
// InvalidArgument naming the first key not in `known` (catches typos in --param).
absl::Status CheckParameterKeys(const nlohmann::json& parameters, const std::vector<std::string>& known);

// Stage timings (the `timings_s` of the reports).
using StageClock = std::chrono::steady_clock;
inline double SecondsSince(StageClock::time_point start) {
  return std::chrono::duration<double>(StageClock::now() - start).count();
}

// "k=v" (from the command line) into parameters[k] = "v".
absl::Status AddParameter(const std::string& key_equals_value, nlohmann::json* parameters);

}  // namespace a3d::workers
