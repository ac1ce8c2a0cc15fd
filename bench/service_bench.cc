// a3d-server throughput and latency, in process on loopback: the real Service (SQLite + blob
// store on a temporary data dir) behind the real ApiServer (gRPC + REST on port 0), driven
// through the same client code the CLI and the workers use. Prints one JSON object: for
// every measurement the median, min and max over --repeats repetitions.
//
//   build-*/bench/service_bench [--repeats 5] [--upload-mib 64] [--jobs 200] [--unary-calls 1000]
//                               [--grpc-compression gzip|none] [--grpc-chunk-kib 1024]
//
// A plain harness rather than Google Benchmark: each measurement is one long, stateful
// operation (a 64 MiB upload, draining a queue of 200 jobs) that must not be repeated an
// adaptive number of times, and every upload needs fresh bytes (the store is content
// addressed, so re-sending the same bytes would be skipped).

#include <stdlib.h>
#include <sys/utsname.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <grpcpp/grpcpp.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "attention3d/v1/blobs.grpc.pb.h"
#include "attention3d/v1/jobs.grpc.pb.h"
#include "attention3d/v1/studies.grpc.pb.h"
#include "core/util/logging.h"
#include "core/util/sha256.h"
#include "core/util/status.h"
#include "proto/rpc/blob_transfer.h"
#include "proto/rpc/channel.h"
#include "server/api/api_server.h"
#include "server/service/service.h"

#ifndef A3D_BUILD_TYPE
#define A3D_BUILD_TYPE "unknown"
#endif

namespace a3d {
namespace {

namespace pb = ::attention3d::v1;
using Clock = std::chrono::steady_clock;
using json = nlohmann::ordered_json;   // keys in the order written

constexpr double kMiB = 1024.0 * 1024.0;
constexpr int64_t kRestBodyBytes = int64_t{4} << 20;   // one PUT body (the server's chunk limit)

struct Flags {
  int repeats = 5;
  int upload_mib = 64;
  int jobs = 200;
  int unary_calls = 1000;
  // What every client in the repository uses (rpc::MakeChannel, rpc::TransferOptions);
  // "none" and other chunk sizes show what those defaults cost.
  std::string grpc_compression = "gzip";
  int grpc_chunk_kib = static_cast<int>(rpc::TransferOptions().chunk_bytes >> 10);
};

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

double Round(double value) { return std::round(value * 100) / 100; }

// Median, min and max of one measurement over the repetitions.
json Summarize(std::vector<double> values, const std::string& unit) {
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  const double median = n % 2 ? values[n / 2] : (values[n / 2 - 1] + values[n / 2]) / 2;
  return {{"median", Round(median)}, {"min", Round(values.front())}, {"max", Round(values.back())},
          {"n", n}, {"unit", unit}};
}

// Nearest-rank percentile of an unsorted sample.
double Percentile(std::vector<double> values, double p) {
  std::sort(values.begin(), values.end());
  const size_t rank = static_cast<size_t>(std::ceil(p * static_cast<double>(values.size())));
  return values[std::max<size_t>(rank, 1) - 1];
}

std::string RandomBytes(int64_t size, uint64_t seed) {
  std::mt19937_64 random(seed);
  std::string bytes(static_cast<size_t>(size), '\0');
  for (int64_t i = 0; i < size; i += 8) {
    const uint64_t word = random();
    std::memcpy(bytes.data() + i, &word, static_cast<size_t>(std::min<int64_t>(8, size - i)));
  }
  return bytes;
}

absl::Status WriteFile(const std::filesystem::path& file, const std::string& bytes) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) return absl::DataLossError(absl::StrCat(ToAbsl(file.string()), ": cannot write"));
  return absl::OkStatus();
}

template <typename Call>
absl::Status Unary(const std::string& token, Call&& call) {
  grpc::ClientContext context;
  rpc::PrepareContext(&context, token, std::chrono::seconds(30));
  return rpc::FromGrpc(call(&context));
}

// The server under test and one client connection to it.
struct Bench {
  std::filesystem::path root;          // data/ (the server's) and scratch/ (the client's)
  std::unique_ptr<server::Service> service;
  std::unique_ptr<server::ApiServer> api;
  std::string token;                   // the bootstrap admin token
  std::string grpc_address;
  bool grpc_gzip = true;
  int64_t grpc_chunk_bytes = 0;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<pb::BlobService::Stub> blobs;
  std::unique_ptr<pb::StudyService::Stub> studies;
  std::unique_ptr<pb::JobService::Stub> jobs;
  int64_t study_id = 0;
  int64_t scan_id = 0;                 // the subject of the benchmark's jobs

  std::filesystem::path scratch() const { return root / "scratch"; }
  ~Bench() {
    if (api) api->Shutdown();
    api.reset();
    service.reset();
    std::error_code ignored;
    std::filesystem::remove_all(root, ignored);
  }
};

// rpc::MakeChannel, or for --grpc-compression none the same channel without gzip.
absl::StatusOr<std::shared_ptr<grpc::Channel>> Connect(const Bench& bench) {
  rpc::ChannelOptions options;
  options.address = bench.grpc_address;
  options.token = bench.token;
  if (bench.grpc_gzip) return rpc::MakeChannel(options);
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(static_cast<int>(options.max_message_bytes));
  args.SetMaxSendMessageSize(static_cast<int>(options.max_message_bytes));
  return grpc::CreateCustomChannel(options.address, grpc::InsecureChannelCredentials(), args);
}

rpc::TransferOptions Transfer(const Bench& bench) {
  rpc::TransferOptions transfer;
  transfer.token = bench.token;
  transfer.chunk_bytes = bench.grpc_chunk_bytes;
  return transfer;
}

absl::Status StartServer(const Flags& flags, Bench* bench) {
  bench->grpc_gzip = flags.grpc_compression == "gzip";
  bench->grpc_chunk_bytes = int64_t{flags.grpc_chunk_kib} << 10;
  std::string root_template = (std::filesystem::temp_directory_path() / "a3d_service_bench_XXXXXX").string();
  if (mkdtemp(root_template.data()) == nullptr) return absl::InternalError("mkdtemp failed under the temp directory");
  bench->root = root_template;
  std::filesystem::create_directories(bench->scratch());
  server::ServiceOptions service_options;
  service_options.data_dir = bench->root / "data";
  std::filesystem::create_directories(service_options.data_dir);
  A3D_ASSIGN_OR_RETURN(bench->service, server::Service::Open(service_options, &bench->token));
  server::ApiServer::Options api_options;
  api_options.max_chunk_bytes = service_options.max_chunk_bytes;
  A3D_ASSIGN_OR_RETURN(bench->api, server::ApiServer::Start(bench->service.get(), api_options));
  bench->grpc_address = absl::StrCat("127.0.0.1:", bench->api->grpc_port());
  A3D_ASSIGN_OR_RETURN(bench->channel, Connect(*bench));
  bench->blobs = pb::BlobService::NewStub(bench->channel);
  bench->studies = pb::StudyService::NewStub(bench->channel);
  bench->jobs = pb::JobService::NewStub(bench->channel);
  return absl::OkStatus();
}

// A study and a scan (a one-file tree) to hang the benchmark's uploads and jobs on.
absl::Status CreateSubjects(Bench* bench) {
  pb::CreateStudyRequest create_study;
  create_study.set_name("service-bench");
  pb::Study study;
  A3D_RETURN_IF_ERROR(Unary(bench->token, [&](auto* c) { return bench->studies->CreateStudy(c, create_study, &study); }));
  bench->study_id = study.id().value();
  const std::filesystem::path tree_dir = bench->scratch() / "scan";
  std::filesystem::create_directories(tree_dir);
  A3D_RETURN_IF_ERROR(WriteFile(tree_dir / "rgb.txt", "# empty\n"));
  A3D_ASSIGN_OR_RETURN(pb::BlobRef tree, rpc::UploadTree(*bench->blobs, bench->study_id, tree_dir, Transfer(*bench)));
  pb::CreateScanRequest create_scan;
  create_scan.mutable_study_id()->set_value(bench->study_id);
  create_scan.set_name("bench-scan");
  *create_scan.mutable_tree() = tree;
  pb::Scan scan;
  A3D_RETURN_IF_ERROR(Unary(bench->token, [&](auto* c) { return bench->studies->CreateScan(c, create_scan, &scan); }));
  bench->scan_id = scan.id().value();
  return absl::OkStatus();
}

// ------------------------------------------------------------------ blobs

// MiB/s of UploadFile on fresh random bytes: client hashing, the chunk stream, the server's
// SHA-256 verification, its fsyncs and the atomic publish.
absl::StatusOr<double> GrpcUploadOnce(const Bench& bench, int64_t size_bytes, uint64_t seed, pb::BlobRef* blob) {
  const std::filesystem::path file = bench.scratch() / "upload.bin";
  A3D_RETURN_IF_ERROR(WriteFile(file, RandomBytes(size_bytes, seed)));
  const rpc::TransferOptions transfer = Transfer(bench);
  const Clock::time_point start = Clock::now();
  A3D_ASSIGN_OR_RETURN(*blob, rpc::UploadFile(*bench.blobs, bench.study_id, file, "application/octet-stream", transfer));
  const double seconds = SecondsSince(start);
  std::filesystem::remove(file);
  return static_cast<double>(size_bytes) / kMiB / seconds;
}

// MiB/s of DownloadBlobToFile: the server's read-side verification, the stream, the client's
// check, write and rename.
absl::StatusOr<double> GrpcDownloadOnce(const Bench& bench, const pb::BlobRef& blob) {
  const std::filesystem::path file = bench.scratch() / "download.bin";
  const rpc::TransferOptions transfer = Transfer(bench);
  const Clock::time_point start = Clock::now();
  A3D_RETURN_IF_ERROR(rpc::DownloadBlobToFile(*bench.blobs, blob, file, transfer));
  const double seconds = SecondsSince(start);
  std::filesystem::remove(file);
  return static_cast<double>(blob.size_bytes()) / kMiB / seconds;
}

absl::Status HttpError(const httplib::Result& result, const std::string& what) {
  if (!result) return absl::UnavailableError(absl::StrCat(ToAbsl(what), ": ", ToAbsl(httplib::to_string(result.error()))));
  return absl::InternalError(absl::StrCat(ToAbsl(what), ": HTTP ", result->status, " ", ToAbsl(result->body)));
}

// MiB/s of a REST upload: client hashing, POST /v1/uploads, then PUT bodies of 4 MiB at
// increasing offsets until the server answers COMPLETE.
absl::StatusOr<double> RestUploadOnce(const Bench& bench, int64_t size_bytes, uint64_t seed) {
  const std::string bytes = RandomBytes(size_bytes, seed);
  httplib::Client http("127.0.0.1", bench.api->http_port());
  http.set_write_timeout(60, 0);
  http.set_read_timeout(60, 0);
  const httplib::Headers auth = {{"Authorization", "Bearer " + bench.token}};
  const Clock::time_point start = Clock::now();
  const json declare = {{"studyId", {{"value", std::to_string(bench.study_id)}}},
                        {"sizeBytes", std::to_string(size_bytes)},
                        {"sha256", Sha256Hex(bytes)},
                        {"mediaType", "application/octet-stream"}};
  httplib::Result created = http.Post("/v1/uploads", auth, declare.dump(), "application/json");
  if (!created || created->status != 200) return HttpError(created, "POST /v1/uploads");
  const std::string upload_id = json::parse(created->body)["uploadId"];
  std::string state;
  for (int64_t offset = 0; offset < size_bytes; offset += kRestBodyBytes) {
    const size_t length = static_cast<size_t>(std::min(kRestBodyBytes, size_bytes - offset));
    const std::string path = absl::StrCat("/v1/uploads/", ToAbsl(upload_id), "?offset=", offset);
    httplib::Result put = http.Put(path.c_str(), auth, bytes.data() + offset, length, "application/octet-stream");
    if (!put || put->status != 200) return HttpError(put, "PUT " + path);
    state = json::parse(put->body)["state"];
  }
  const double seconds = SecondsSince(start);
  if (state != "UPLOAD_STATE_COMPLETE") {
    return absl::InternalError(absl::StrCat("REST upload ", ToAbsl(upload_id), " ended ", ToAbsl(state)));
  }
  return static_cast<double>(size_bytes) / kMiB / seconds;
}

// ------------------------------------------------------------------ jobs

// Queues `count` ingest jobs on the bench scan; returns jobs per second.
absl::StatusOr<double> SubmitJobs(const Bench& bench, int count) {
  pb::SubmitJobRequest request;
  request.set_type("ingest");
  request.mutable_subject()->mutable_scan_id()->set_value(bench.scan_id);
  const Clock::time_point start = Clock::now();
  for (int i = 0; i < count; ++i) {
    pb::Job job;
    A3D_RETURN_IF_ERROR(Unary(bench.token, [&](auto* c) { return bench.jobs->SubmitJob(c, request, &job); }));
  }
  return count / SecondsSince(start);
}

// One worker's loop: lease, one heartbeat, complete, until nothing is queued. Returns the
// number of jobs it completed.
absl::StatusOr<int> DrainAsWorker(const Bench& bench, const std::string& worker_id) {
  A3D_ASSIGN_OR_RETURN(std::shared_ptr<grpc::Channel> channel, Connect(bench));
  std::unique_ptr<pb::WorkerService::Stub> worker = pb::WorkerService::NewStub(channel);
  pb::LeaseJobRequest lease_request;
  lease_request.set_worker_id(worker_id);
  lease_request.add_job_types("ingest");
  int completed = 0;
  while (true) {
    pb::LeaseJobResponse lease;
    A3D_RETURN_IF_ERROR(Unary(bench.token, [&](auto* c) { return worker->LeaseJob(c, lease_request, &lease); }));
    if (!lease.leased()) return completed;
    pb::HeartbeatRequest heartbeat;
    *heartbeat.mutable_id() = lease.job().id();
    heartbeat.set_lease_token(lease.lease_token());
    heartbeat.set_progress_fraction(0.5);
    heartbeat.set_progress_message("bench");
    pb::HeartbeatResponse beat;
    A3D_RETURN_IF_ERROR(Unary(bench.token, [&](auto* c) { return worker->Heartbeat(c, heartbeat, &beat); }));
    pb::CompleteJobRequest complete;
    *complete.mutable_id() = lease.job().id();
    complete.set_lease_token(lease.lease_token());
    complete.set_succeeded(true);
    pb::Job done;
    A3D_RETURN_IF_ERROR(Unary(bench.token, [&](auto* c) { return worker->CompleteJob(c, complete, &done); }));
    if (done.state() != pb::JOB_STATE_SUCCEEDED) {
      return absl::InternalError(absl::StrCat("job ", done.id().value(), " ended ", pb::JobState_Name(done.state())));
    }
    ++completed;
  }
}

// Drains the queue with `threads` workers (one channel each); returns jobs per second and
// checks that exactly `expected` jobs were completed.
absl::StatusOr<double> DrainJobs(const Bench& bench, int threads, int expected) {
  std::vector<absl::StatusOr<int>> results(threads, 0);
  std::vector<std::thread> workers;
  const Clock::time_point start = Clock::now();
  for (int t = 0; t < threads; ++t) {
    workers.emplace_back([&, t] { results[t] = DrainAsWorker(bench, absl::StrCat("bench-worker-", t)); });
  }
  for (std::thread& worker : workers) worker.join();
  const double seconds = SecondsSince(start);
  int completed = 0;
  for (const absl::StatusOr<int>& result : results) {
    if (!result.ok()) return result.status();
    completed += *result;
  }
  if (completed != expected) {
    return absl::InternalError(absl::StrCat(threads, " workers completed ", completed, " jobs, expected ", expected));
  }
  return expected / seconds;
}

// ------------------------------------------------------------------ unary latency

// Microseconds of each of `calls` GetStudy round trips.
absl::StatusOr<std::vector<double>> GetStudyLatenciesUs(const Bench& bench, int calls) {
  pb::GetStudyRequest request;
  request.mutable_id()->set_value(bench.study_id);
  std::vector<double> latencies_us;
  latencies_us.reserve(calls);
  for (int i = 0; i < calls; ++i) {
    pb::Study study;
    const Clock::time_point start = Clock::now();
    A3D_RETURN_IF_ERROR(Unary(bench.token, [&](auto* c) { return bench.studies->GetStudy(c, request, &study); }));
    latencies_us.push_back(SecondsSince(start) * 1e6);
  }
  return latencies_us;
}

// ------------------------------------------------------------------ report

std::string CpuModel() {
  std::ifstream cpuinfo("/proc/cpuinfo");
  for (std::string line; std::getline(cpuinfo, line);) {
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  }
  return "unknown";
}

json MachineInfo() {
  utsname system{};
  uname(&system);
  return {{"nproc", std::thread::hardware_concurrency()},
          {"cpu", CpuModel()},
          {"kernel", absl::StrCat(system.sysname, " ", system.release)},
          {"build_type", A3D_BUILD_TYPE},
          {"temp_dir", std::filesystem::temp_directory_path().string()}};
}

struct Samples {
  std::vector<double> grpc_upload, grpc_download, rest_upload;
  std::vector<double> submit, drain_1, drain_4;
  std::vector<double> unary_p50, unary_p99;
};

absl::Status RunRepetition(const Bench& bench, const Flags& flags, int repetition, Samples* samples) {
  const int64_t size_bytes = int64_t{flags.upload_mib} << 20;
  const uint64_t seed = 1000 + 2 * static_cast<uint64_t>(repetition);  // fresh bytes every time
  pb::BlobRef blob;
  A3D_ASSIGN_OR_RETURN(double upload, GrpcUploadOnce(bench, size_bytes, seed, &blob));
  samples->grpc_upload.push_back(upload);
  A3D_ASSIGN_OR_RETURN(double download, GrpcDownloadOnce(bench, blob));
  samples->grpc_download.push_back(download);
  A3D_ASSIGN_OR_RETURN(double rest, RestUploadOnce(bench, size_bytes, seed + 1));
  samples->rest_upload.push_back(rest);
  for (int threads : {1, 4}) {
    A3D_ASSIGN_OR_RETURN(double submitted, SubmitJobs(bench, flags.jobs));
    samples->submit.push_back(submitted);
    A3D_ASSIGN_OR_RETURN(double drained, DrainJobs(bench, threads, flags.jobs));
    (threads == 1 ? samples->drain_1 : samples->drain_4).push_back(drained);
  }
  A3D_ASSIGN_OR_RETURN(std::vector<double> latencies_us, GetStudyLatenciesUs(bench, flags.unary_calls));
  samples->unary_p50.push_back(Percentile(latencies_us, 0.50));
  samples->unary_p99.push_back(Percentile(latencies_us, 0.99));
  return absl::OkStatus();
}

json Report(const Flags& flags, const Samples& samples, double total_seconds) {
  return {
      {"benchmark", "service_bench"},
      {"machine", MachineInfo()},
      {"parameters",
       {{"repeats", flags.repeats},
        {"upload_mib", flags.upload_mib},
        {"grpc_compression", flags.grpc_compression},
        {"grpc_chunk_bytes", int64_t{flags.grpc_chunk_kib} << 10},
        {"rest_body_bytes", kRestBodyBytes},
        {"jobs", flags.jobs},
        {"unary_calls", flags.unary_calls}}},
      {"grpc_upload", Summarize(samples.grpc_upload, "MiB/s")},
      {"grpc_download", Summarize(samples.grpc_download, "MiB/s")},
      {"rest_upload", Summarize(samples.rest_upload, "MiB/s")},
      {"job_submit", Summarize(samples.submit, "jobs/s")},   // one sample per drain: 2 per repetition
      {"job_lease_heartbeat_complete_1_worker", Summarize(samples.drain_1, "jobs/s")},
      {"job_lease_heartbeat_complete_4_workers", Summarize(samples.drain_4, "jobs/s")},
      {"get_study_latency_p50", Summarize(samples.unary_p50, "us")},
      {"get_study_latency_p99", Summarize(samples.unary_p99, "us")},
      {"total_seconds", Round(total_seconds)},
  };
}

absl::Status Run(const Flags& flags) {
  const Clock::time_point start = Clock::now();
  Bench bench;
  A3D_RETURN_IF_ERROR(StartServer(flags, &bench));
  A3D_RETURN_IF_ERROR(CreateSubjects(&bench));
  // The scan's own ingest job, queued by CreateScan, is drained first so each measured
  // drain sees exactly --jobs jobs. GetStudy calls warm the connection.
  A3D_RETURN_IF_ERROR(DrainJobs(bench, 1, 1).status());
  A3D_RETURN_IF_ERROR(GetStudyLatenciesUs(bench, 50).status());
  Samples samples;
  for (int repetition = 0; repetition < flags.repeats; ++repetition) {
    A3D_RETURN_IF_ERROR(RunRepetition(bench, flags, repetition, &samples));
  }
  std::cout << Report(flags, samples, SecondsSince(start)).dump(2) << std::endl;
  return absl::OkStatus();
}

}  // namespace
}  // namespace a3d

int main(int argc, char** argv) {
  a3d::InitLoggingFromEnvironment();
  // The service logs every job at info; that is noise here unless A3D_LOG_LEVEL asks for it.
  if (std::getenv("A3D_LOG_LEVEL") == nullptr) a3d::SetLogLevel(a3d::LogLevel::kWarning);
  a3d::Flags flags;
  CLI::App app{"service_bench: a3d-server upload, download, job queue and unary-call timings (JSON on stdout)"};
  app.add_option("--repeats", flags.repeats, "Repetitions of every measurement")->check(CLI::PositiveNumber);
  app.add_option("--upload-mib", flags.upload_mib, "Size of each uploaded file in MiB")->check(CLI::PositiveNumber);
  app.add_option("--jobs", flags.jobs, "Jobs per queue drain")->check(CLI::PositiveNumber);
  app.add_option("--unary-calls", flags.unary_calls, "GetStudy calls per latency sample")->check(CLI::PositiveNumber);
  app.add_option("--grpc-compression", flags.grpc_compression, "gRPC message compression of the clients")
      ->check(CLI::IsMember({"gzip", "none"}));
  app.add_option("--grpc-chunk-kib", flags.grpc_chunk_kib, "UploadFile chunk size in KiB (the server takes up to 4096)")
      ->check(CLI::Range(1, 4096));
  CLI11_PARSE(app, argc, argv);
  const absl::Status status = a3d::Run(flags);
  if (!status.ok()) {
    std::cerr << "service_bench: error: " << status.message() << "\n";
    return 1;
  }
  return 0;
}
