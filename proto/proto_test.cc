// The contract compiles and its messages carry the protobuf JSON mapping that the REST front
// end will serve: the same schema for gRPC and REST.
#include <google/protobuf/util/json_util.h>

#include "attention3d/v1/jobs.grpc.pb.h"
#include "attention3d/v1/studies.grpc.pb.h"
#include "gtest/gtest.h"

namespace {

using attention3d::v1::Job;
using attention3d::v1::JobState;

TEST(ProtoContract, JobRoundTripsThroughJson) {
  Job job;
  job.mutable_id()->set_value(42);
  job.mutable_study_id()->set_value(7);
  job.set_type("ingest");
  job.set_state(attention3d::v1::JOB_STATE_LEASED);
  job.set_progress_fraction(0.25);
  (*job.mutable_inputs())["recording"].set_sha256("ab12");
  std::string json;
  ASSERT_TRUE(google::protobuf::util::MessageToJsonString(job, &json).ok());
  // lowerCamelCase field names and enum names as strings, as REST clients will see them.
  EXPECT_NE(json.find("\"progressFraction\":0.25"), std::string::npos) << json;
  EXPECT_NE(json.find("\"state\":\"JOB_STATE_LEASED\""), std::string::npos) << json;
  Job parsed;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(json, &parsed).ok());
  EXPECT_EQ(parsed.id().value(), 42);
  EXPECT_EQ(parsed.inputs().at("recording").sha256(), "ab12");
  EXPECT_EQ(parsed.state(), attention3d::v1::JOB_STATE_LEASED);
}

TEST(ProtoContract, UnknownJsonFieldsAreRejected) {
  attention3d::v1::CreateStudyRequest request;
  EXPECT_FALSE(google::protobuf::util::JsonStringToMessage(R"({"name": "shop", "nmae": "x"})", &request).ok());
  EXPECT_TRUE(google::protobuf::util::JsonStringToMessage(R"({"name": "shop"})", &request).ok());
  EXPECT_EQ(request.name(), "shop");
}

TEST(ProtoContract, ServicesDeclareTheirMethods) {
  const google::protobuf::FileDescriptor* file = Job::descriptor()->file();
  const auto* worker = file->FindServiceByName("WorkerService");
  ASSERT_NE(worker, nullptr);
  EXPECT_NE(worker->FindMethodByName("LeaseJob"), nullptr);
  EXPECT_NE(worker->FindMethodByName("Heartbeat"), nullptr);
  EXPECT_TRUE(file->FindServiceByName("JobService")->FindMethodByName("WatchJob")->server_streaming());
  // The generated stub exists (the gRPC plugin ran).
  EXPECT_STREQ(attention3d::v1::WorkerService::service_full_name(), "attention3d.v1.WorkerService");
}

}  // namespace
