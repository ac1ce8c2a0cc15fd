#pragma once
// The fixture of server_api_test: an ApiServer on loopback port 0 over a FakeService, an
// httplib client for REST and a gRPC channel, and helpers shared by the REST and gRPC tests.

#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "attention3d/v1/access.grpc.pb.h"
#include "attention3d/v1/analytics.grpc.pb.h"
#include "attention3d/v1/blobs.grpc.pb.h"
#include "attention3d/v1/capture.grpc.pb.h"
#include "attention3d/v1/jobs.grpc.pb.h"
#include "attention3d/v1/rois.grpc.pb.h"
#include "attention3d/v1/studies.grpc.pb.h"
#include "proto/rpc/channel.h"
#include "server/api/api_server.h"
#include "server/api/fake_service.h"
#include "server/api/status_mapping.h"
#include "tests/support/test_support.h"

namespace a3d::server::testing {

using json = nlohmann::json;

inline constexpr char kSha[] = "5d41402abc4b2a76b9719d911017c592";

inline pb::Job MakeJob(int64_t version, pb::JobState state) {
  pb::Job job;
  job.mutable_id()->set_value(11);
  job.set_type("ingest");
  job.set_state(state);
  job.set_version(version);
  return job;
}

inline std::vector<nlohmann::json> NdjsonLines(const std::string& body) {
  std::vector<json> lines;
  std::istringstream in(body);
  for (std::string line; std::getline(in, line);) lines.push_back(json::parse(line));
  return lines;
}

class ApiTest : public ::testing::Test {
 protected:
  void SetUp() override { StartServer(ApiServer::Options()); }

  void StartServer(ApiServer::Options options) {
    options.max_chunk_bytes = 4;  // small, so PUT bodies are split into several chunks
    absl::StatusOr<std::unique_ptr<ApiServer>> server = ApiServer::Start(&service_, options);
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    ASSERT_GT(server_->grpc_port(), 0);
    ASSERT_GT(server_->http_port(), 0);
    if (!options.tls_cert_file.empty()) return;
    http_ = std::make_unique<httplib::Client>("127.0.0.1", server_->http_port());
    rpc::ChannelOptions channel;
    channel.address = "127.0.0.1:" + std::to_string(server_->grpc_port());
    absl::StatusOr<std::shared_ptr<grpc::Channel>> made = rpc::MakeChannel(channel);
    ASSERT_TRUE(made.ok()) << made.status();
    channel_ = *made;
  }

  static httplib::Headers Auth(const std::string& token = kAdminToken) {
    return {{"Authorization", "Bearer " + token}};
  }

  httplib::Result Send(const std::string& method, const std::string& path,
                       const std::string& body = "", const std::string& token = kAdminToken) {
    if (method == "GET") return http_->Get(path, Auth(token));
    if (method == "POST") return http_->Post(path, Auth(token), body, "application/json");
    if (method == "PUT") return http_->Put(path, Auth(token), body, "application/octet-stream");
    if (method == "DELETE") return http_->Delete(path, Auth(token));
    ADD_FAILURE() << "no such method in the test: " << method;
    return http_->Get(path);
  }

  static void ExpectJsonError(const httplib::Result& result, int http_status, const std::string& code) {
    ASSERT_TRUE(result) << httplib::to_string(result.error());
    EXPECT_EQ(result->status, http_status) << result->body;
    EXPECT_EQ(result->get_header_value("Content-Type"), "application/json");
    const json body = json::parse(result->body);
    EXPECT_EQ(body["error"]["code"], code) << result->body;
    EXPECT_EQ(body["error"]["httpStatus"], http_status) << result->body;
    EXPECT_FALSE(body["error"]["message"].get<std::string>().empty()) << result->body;
  }

  static void Prepare(grpc::ClientContext* context, const std::string& token = kAdminToken) {
    rpc::PrepareContext(context, token, std::chrono::milliseconds(20'000));
  }

  // Calls a unary RPC and checks the service got exactly `request` from the admin token.
  template <typename Stub, typename Request, typename Response>
  void ExpectForwarded(Stub& stub, grpc::Status (Stub::*rpc)(grpc::ClientContext*, const Request&, Response*),
                       const Request& request, const std::string& service_method) {
    grpc::ClientContext context;
    Prepare(&context);
    Response response;
    const grpc::Status status = (stub.*rpc)(&context, request, &response);
    EXPECT_NE(status.error_code(), grpc::StatusCode::UNAUTHENTICATED) << service_method;
    EXPECT_NE(status.error_code(), grpc::StatusCode::UNIMPLEMENTED) << service_method;
    EXPECT_EQ(service_.Calls(service_method), 1) << service_method;
    EXPECT_EQ(service_.LastRequest(service_method), request.ShortDebugString()) << service_method;
    EXPECT_EQ(service_.LastCaller(), "admin") << service_method;
  }

  FakeService service_;  // declared first: outlives the server
  std::unique_ptr<ApiServer> server_;
  std::unique_ptr<httplib::Client> http_;
  std::shared_ptr<grpc::Channel> channel_;
};

}  // namespace a3d::server::testing
