// The ROI routes and RPCs (rois.proto RoiService) over real loopback sockets, against the
// fake Service: what each REST route and each RPC hands the service, and the REST rules
// (ids from the path, a body naming another id refused, 405 with Allow).

#include "server/api/api_test_fixture.h"

namespace a3d::server {
namespace {

using ::a3d::server::testing::ApiTest;
using nlohmann::json;

TEST_F(ApiTest, EveryRoiRouteTranslatesIntoItsServiceCall) {
  struct Case {
    std::string method, path, body, service_method, request;
  };
  const std::vector<Case> cases = {
      {"PUT", "/v1/studies/2/roi-definitions", R"({"folder":{"sha256":"ab","sizeBytes":"10"}})", "SetRoiDefinitions",
       R"(study_id { value: 2 } folder { sha256: "ab" size_bytes: 10 })"},
      {"GET", "/v1/studies/2/roi-definitions", "", "GetRoiDefinitions", "study_id { value: 2 }"},
      {"DELETE", "/v1/studies/2/roi-definitions", "", "DeleteRoiDefinitions", "study_id { value: 2 }"},
      {"GET", "/v1/studies/2/roi-definitions/7", "", "GetRoi", "study_id { value: 2 } roi_id { value: 7 }"},
      {"PUT", "/v1/studies/2/roi-definitions/7",
       R"({"roi":{"name":"cereal_a","parts":[{"part":0,"image":"front.png","blob":{"sha256":"cd"}}]}})", "PutRoi",
       R"(study_id { value: 2 } roi { id { value: 7 } name: "cereal_a" parts { image: "front.png" blob { sha256: "cd" } } })"},
      {"DELETE", "/v1/studies/2/roi-definitions/7", "", "DeleteRoi", "study_id { value: 2 } roi_id { value: 7 }"},
      {"GET", "/v1/models/3/rois", "", "ListModelRois", "model_id { value: 3 }"},
      {"PUT", "/v1/models/3/rois", R"({"roiFaces":{"sha256":"ef"},"rois":{"sha256":"01"}})", "ReplaceModelRois",
       R"(model_id { value: 3 } roi_faces { sha256: "ef" } rois { sha256: "01" })"},
      {"DELETE", "/v1/models/3/rois", "", "DeleteModelRois", "model_id { value: 3 }"},
      {"DELETE", "/v1/models/3/rois/7", "", "DeleteModelRoi", "model_id { value: 3 } roi_id { value: 7 }"},
      {"PUT", "/v1/models/3/rois3d", R"({"rois3d":{"sha256":"45"}})", "SetModelManualRois",
       R"(model_id { value: 3 } rois3d { sha256: "45" })"},
      {"DELETE", "/v1/models/3/rois3d", "", "DeleteModelManualRois", "model_id { value: 3 }"},
      {"PUT", "/v1/scans/6/roi-polygons", R"({"csv":{"sha256":"23"}})", "SetScanRoiPolygons",
       R"(scan_id { value: 6 } csv { sha256: "23" })"},
      {"GET", "/v1/scans/6/roi-polygons", "", "GetScanRoiPolygons", "scan_id { value: 6 }"},
      {"DELETE", "/v1/scans/6/roi-polygons", "", "DeleteScanRoiPolygons", "scan_id { value: 6 }"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.method + " " + c.path);
    const int calls_before = service_.Calls(c.service_method);
    httplib::Result result = Send(c.method, c.path, c.body);
    ASSERT_TRUE(result);
    EXPECT_EQ(result->status, 200) << result->body;
    ASSERT_TRUE(json::accept(result->body)) << result->body;
    EXPECT_EQ(service_.Calls(c.service_method), calls_before + 1);
    EXPECT_EQ(service_.LastRequest(c.service_method), c.request);
  }
  // Answers are the messages in protobuf JSON, every field printed.
  const json roi = json::parse(Send("GET", "/v1/studies/2/roi-definitions/7")->body);
  EXPECT_EQ(roi["id"]["value"], "7");
  EXPECT_EQ(roi["name"], "cereal_a");
  EXPECT_TRUE(roi["parts"].is_array());
}

TEST_F(ApiTest, RoiRoutesRefuseAnotherIdInTheBodyUnknownFieldsAndWrongMethods) {
  ExpectJsonError(Send("PUT", "/v1/studies/2/roi-definitions/7", R"({"roi":{"id":{"value":"8"},"name":"a"}})"), 400,
                  "INVALID_ARGUMENT");
  ExpectJsonError(Send("PUT", "/v1/studies/2/roi-definitions", R"({"folderr":{}})"), 400, "INVALID_ARGUMENT");
  ExpectJsonError(Send("GET", "/v1/studies/2/roi-definitions/x"), 400, "INVALID_ARGUMENT");
  EXPECT_EQ(service_.Calls("PutRoi") + service_.Calls("SetRoiDefinitions") + service_.Calls("GetRoi"), 0);
  httplib::Result wrong = Send("POST", "/v1/models/3/rois", "{}");
  ExpectJsonError(wrong, 405, "METHOD_NOT_ALLOWED");
  EXPECT_EQ(wrong->get_header_value("Allow"), "GET, PUT, DELETE, HEAD");
  // Errors of the service come back mapped, e.g. NOT_FOUND -> 404.
  service_.FailNext("GetScanRoiPolygons", absl::NotFoundError("scan 6 has no manual ROI polygons"));
  ExpectJsonError(Send("GET", "/v1/scans/6/roi-polygons"), 404, "NOT_FOUND");
}

TEST_F(ApiTest, EveryRoiRpcForwardsItsRequest) {
  auto rois = pb::RoiService::NewStub(channel_);
  using RS = pb::RoiService::Stub;
  pb::SetRoiDefinitionsRequest set;
  set.mutable_study_id()->set_value(1);
  set.mutable_folder()->set_sha256("ab");
  ExpectForwarded(*rois, &RS::SetRoiDefinitions, set, "SetRoiDefinitions");
  pb::GetRoiDefinitionsRequest get_all;
  get_all.mutable_study_id()->set_value(1);
  ExpectForwarded(*rois, &RS::GetRoiDefinitions, get_all, "GetRoiDefinitions");
  pb::GetRoiRequest get;
  get.mutable_study_id()->set_value(1);
  get.mutable_roi_id()->set_value(4);
  ExpectForwarded(*rois, &RS::GetRoi, get, "GetRoi");
  pb::PutRoiRequest put;
  put.mutable_study_id()->set_value(1);
  put.mutable_roi()->mutable_id()->set_value(4);
  put.mutable_roi()->add_parts()->set_image("front.png");
  ExpectForwarded(*rois, &RS::PutRoi, put, "PutRoi");
  pb::DeleteRoiRequest remove;
  remove.mutable_study_id()->set_value(1);
  remove.mutable_roi_id()->set_value(4);
  ExpectForwarded(*rois, &RS::DeleteRoi, remove, "DeleteRoi");
  pb::DeleteRoiDefinitionsRequest clear;
  clear.mutable_study_id()->set_value(1);
  ExpectForwarded(*rois, &RS::DeleteRoiDefinitions, clear, "DeleteRoiDefinitions");
  pb::ListModelRoisRequest list;
  list.mutable_model_id()->set_value(3);
  ExpectForwarded(*rois, &RS::ListModelRois, list, "ListModelRois");
  pb::ReplaceModelRoisRequest replace;
  replace.mutable_model_id()->set_value(3);
  replace.mutable_roi_faces()->set_sha256("ef");
  ExpectForwarded(*rois, &RS::ReplaceModelRois, replace, "ReplaceModelRois");
  pb::DeleteModelRoiRequest remove_model_roi;
  remove_model_roi.mutable_model_id()->set_value(3);
  remove_model_roi.mutable_roi_id()->set_value(4);
  ExpectForwarded(*rois, &RS::DeleteModelRoi, remove_model_roi, "DeleteModelRoi");
  pb::DeleteModelRoisRequest clear_model;
  clear_model.mutable_model_id()->set_value(3);
  ExpectForwarded(*rois, &RS::DeleteModelRois, clear_model, "DeleteModelRois");
  pb::SetModelManualRoisRequest manual;
  manual.mutable_model_id()->set_value(3);
  manual.mutable_rois3d()->set_sha256("45");
  ExpectForwarded(*rois, &RS::SetModelManualRois, manual, "SetModelManualRois");
  pb::DeleteModelManualRoisRequest delete_manual;
  delete_manual.mutable_model_id()->set_value(3);
  ExpectForwarded(*rois, &RS::DeleteModelManualRois, delete_manual, "DeleteModelManualRois");
  pb::SetScanRoiPolygonsRequest polygons;
  polygons.mutable_scan_id()->set_value(6);
  polygons.mutable_csv()->set_sha256("23");
  ExpectForwarded(*rois, &RS::SetScanRoiPolygons, polygons, "SetScanRoiPolygons");
  pb::GetScanRoiPolygonsRequest get_polygons;
  get_polygons.mutable_scan_id()->set_value(6);
  ExpectForwarded(*rois, &RS::GetScanRoiPolygons, get_polygons, "GetScanRoiPolygons");
  pb::DeleteScanRoiPolygonsRequest delete_polygons;
  delete_polygons.mutable_scan_id()->set_value(6);
  ExpectForwarded(*rois, &RS::DeleteScanRoiPolygons, delete_polygons, "DeleteScanRoiPolygons");
}

}  // namespace
}  // namespace a3d::server
