// a3d-worker: runs the processing stages, leased from a3d-server or locally on files.
//   a3d-worker --server HOST:PORT --token T [--concurrency N] ...   lease jobs until stopped
//   a3d-worker run STAGE --input DIR --out OUT [--param k=v ...]     one stage on local files
//   a3d-worker run all --data DIR --out OUT                         every stage on a capture
//   a3d-worker stages                                               list the stages
// Exit status: 0 success, 1 bad input or failure, 2 usage error.

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "absl/strings/str_join.h"
#include "core/util/logging.h"
#include "core/util/status.h"
#include "proto/rpc/channel.h"
#include "workers/lease_loop.h"
#include "workers/pipeline.h"
#include "workers/stage.h"

namespace {
namespace fs = std::filesystem;
using a3d::workers::StageResult;

int Fail(const std::string& what, const absl::Status& status) {
  std::cerr << "a3d-worker " << what << ": error: " << status.message() << "\n";
  return 1;
}

// OUT must be new or empty; --overwrite clears it first.
absl::Status PrepareOut(const fs::path& out, bool overwrite) {
  std::error_code error;
  if (fs::exists(out, error) && !fs::is_empty(out, error)) {
    if (!overwrite) {
      return absl::AlreadyExistsError(out.string() + ": already exists and is not empty (use --overwrite)");
    }
    fs::remove_all(out, error);
    if (error) return absl::PermissionDeniedError(out.string() + ": cannot remove: " + error.message());
  }
  fs::create_directories(out, error);
  if (error) return absl::PermissionDeniedError(out.string() + ": cannot create: " + error.message());
  return absl::OkStatus();
}

// "stage: NN %" on stderr when the percentage changes (only on a terminal).
a3d::Progress ConsoleProgress() {
  if (!isatty(fileno(stderr))) return a3d::Progress();
  auto last = std::make_shared<int>(-1);
  return a3d::Progress(
      [last](double fraction, std::string_view message) {
        const int percent = static_cast<int>(fraction * 100);
        if (percent == *last) return;
        *last = percent;
        std::fprintf(stderr, "\r\033[K%3d %% %.*s", percent, static_cast<int>(message.size()), message.data());
        if (percent == 100) std::fprintf(stderr, "\r\033[K");
      },
      nullptr);
}

int RunOneStage(const std::string& stage, const fs::path& input, const fs::path& out,
                const std::vector<std::string>& params, bool overwrite) {
  a3d::workers::StageContext context;
  context.input_dir = input;
  context.output_dir = out;
  context.progress = ConsoleProgress();
  for (const std::string& param : params) {
    const absl::Status status = a3d::workers::AddParameter(param, &context.parameters);
    if (!status.ok()) return Fail("run " + stage, status);
  }
  std::error_code error;
  const bool existed = fs::exists(out, error);
  absl::Status status = PrepareOut(out, overwrite);
  if (!status.ok()) return Fail("run " + stage, status);
  const absl::StatusOr<StageResult> result = a3d::workers::RunStage(stage, context);
  if (!result.ok()) {
    // Leave no half-written output behind (an existing, empty OUT is emptied again).
    if (existed) {
      for (const auto& entry : fs::directory_iterator(out, error)) fs::remove_all(entry.path(), error);
    } else {
      fs::remove_all(out, error);
    }
    return Fail("run " + stage, result.status());
  }
  std::cout << stage << ": " << result->headline << "\n";
  for (const auto& [name, path] : result->outputs) std::cout << fmt::format("  {:<14} {}\n", name, (out / path).string());
  return 0;
}

int RunAll(const fs::path& data, const fs::path& out, bool overwrite) {
  const absl::Status status = PrepareOut(out, overwrite);
  if (!status.ok()) return Fail("run all", status);
  a3d::workers::PipelineOptions options;
  options.progress = ConsoleProgress();
  options.on_task = [](const a3d::workers::TaskOutcome& outcome) {
    const std::string what = outcome.status.ok() ? outcome.result.headline : std::string(outcome.status.message());
    const char* state = outcome.skipped ? "skipped" : outcome.status.ok() ? "ok" : "FAILED";
    std::cout << fmt::format("{:<18} {:<18} {:<7} {:6.2f} s  {}\n", outcome.task.stage, outcome.task.subject, state,
                             outcome.seconds, what)
              << std::flush;
  };
  const auto start = std::chrono::steady_clock::now();
  const auto outcomes = a3d::workers::RunPipeline(data, out, options);
  if (!outcomes.ok()) return Fail("run all", outcomes.status());
  int failed = 0, skipped = 0;
  for (const auto& outcome : *outcomes) {
    failed += !outcome.status.ok();
    skipped += outcome.skipped;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << fmt::format(
      "run all: {} tasks over {} stages, {} succeeded, {} failed, {} skipped in {:.1f} s; outputs in {}\n",
      outcomes->size(), a3d::workers::PipelineSteps().size(), outcomes->size() - failed - skipped, failed, skipped,
      seconds, out.string());
  return failed == 0 ? 0 : 1;
}

// SIGINT/SIGTERM are taken by one thread (sigwait), so the lease loops see them as a
// StopSignal: the first stops leasing and lets jobs finish, the second abandons them.
void HandleSignals(a3d::workers::StopSignal& stop) {
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::thread([&stop, signals] {
    for (int count = 0;; ++count) {
      int signal = 0;
      if (sigwait(&signals, &signal) != 0) return;
      if (count == 0) {
        A3D_LOG_WARN("signal {}: no more leases; finishing the jobs in hand (again to abandon them)", signal);
        stop.RequestStop();
      } else {
        A3D_LOG_WARN("signal {}: abandoning the jobs in hand", signal);
        stop.RequestAbandon();
      }
    }
  }).detach();
}

int Serve(const a3d::rpc::ChannelOptions& channel_options, a3d::workers::WorkerOptions options) {
  static a3d::workers::StopSignal stop;  // outlives the detached signal thread
  HandleSignals(stop);
  const auto channel = a3d::rpc::MakeChannel(channel_options);
  if (!channel.ok()) return Fail("", channel.status());
  options.token = channel_options.token;
  A3D_LOG_INFO("a3d-worker: serving {} with {} loop(s), stages {}", channel_options.address, options.concurrency,
               absl::StrJoin(a3d::workers::StageNames(), ", "));
  const absl::StatusOr<a3d::workers::WorkerStats> stats = a3d::workers::RunWorker(*channel, options, stop);
  if (!stats.ok()) return Fail("", stats.status());
  A3D_LOG_INFO("a3d-worker: {} succeeded, {} failed, {} cancelled, {} dropped (lease lost)", stats->succeeded,
               stats->failed, stats->cancelled, stats->lost);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  a3d::InitLoggingFromEnvironment();
  CLI::App app{"a3d-worker: runs Attention3D processing stages, leased from a3d-server or on local files"};
  a3d::rpc::ChannelOptions channel;
  a3d::workers::WorkerOptions worker;
  int64_t lease_ms = 30'000;
  app.add_option("--server", channel.address, "a3d-server gRPC address, host:port");
  app.add_option("--token", channel.token, "API token (worker or admin role)")->envname("A3D_TOKEN");
  app.add_option("--concurrency", worker.concurrency, "Jobs run at once")->default_val(1);
  app.add_option("--worker-id", worker.worker_id, "Name in the job table (default host:pid)");
  app.add_option("--tls-ca", channel.tls_ca_file, "PEM CA certificate of the server (enables TLS)");
  app.add_option("--lease-ms", lease_ms, "Lease duration; heartbeats every third of it")->default_val(30'000);
  app.add_option("--work-dir", worker.work_dir, "Where job folders are made (default: system temp dir)");
  app.add_flag("--once", worker.once, "Exit when the queue is empty");

  CLI::App* run = app.add_subcommand("run", "Run a stage (or 'all') on local files, without a server");
  std::string stage;
  std::string input, out, data;
  std::vector<std::string> params;
  bool overwrite = false;
  run->add_option("stage", stage, "Stage name (" + absl::StrJoin(a3d::workers::StageNames(), ", ") + ") or 'all'")
      ->required();
  run->add_option("--input", input, "Input folder of the stage (run STAGE)");
  run->add_option("--data", data, "Capture folder as a3d-sim writes it (run all)");
  run->add_option("--out", out, "Output folder (must be new or empty unless --overwrite)")->required();
  run->add_option("--param", params, "Stage parameter key=value (repeatable)");
  run->add_flag("--overwrite", overwrite, "Replace an existing output folder");
  CLI::App* stages = app.add_subcommand("stages", "List the stages this worker runs");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    return app.exit(error) == 0 ? 0 : 2;
  }
  if (stages->parsed()) {
    for (const auto& info : a3d::workers::Stages()) std::cout << fmt::format("{:<12} {}\n", info.name, info.description);
    return 0;
  }
  if (run->parsed()) {
    if (stage == "all") {
      if (data.empty()) return Fail("run all", absl::InvalidArgumentError("--data DIR is required"));
      return RunAll(data, out, overwrite);
    }
    if (input.empty()) return Fail("run " + stage, absl::InvalidArgumentError("--input DIR is required"));
    return RunOneStage(stage, input, out, params, overwrite);
  }
  if (channel.address.empty() || channel.token.empty()) {
    std::cerr << "a3d-worker: --server and --token are required (or use 'run')\n" << app.help();
    return 2;
  }
  worker.lease = std::chrono::milliseconds(lease_ms);
  return Serve(channel, worker);
}
