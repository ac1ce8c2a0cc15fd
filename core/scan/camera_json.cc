#include "core/scan/camera_json.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/geometry/pose_conventions.h"
#include "core/scan/tum_format.h"
#include "core/util/file_io.h"
#include "core/util/status.h"
#include "core/util/text_position.h"

namespace a3d {
namespace fs = std::filesystem;
namespace {

using Json = nlohmann::json;
using KeyPath = std::vector<std::string>;

// Resolves keys of one parsed camera.json and phrases every error with file, line and key.
class JsonFields {
 public:
  JsonFields(std::string_view text, std::string_view source) : text_(text), source_(source) {}
  // absl::string_view parameters below: Debian's abseil does not take std::string_view.

  std::string Where(const KeyPath& path) const {
    const int line = LineOfJsonKey(text_, path);
    return line > 0 ? absl::StrCat(source_, ":", line) : source_;
  }

  absl::Status Error(const KeyPath& path, absl::string_view message) const {
    return absl::InvalidArgumentError(
        absl::StrCat(Where(path), ": '", absl::StrJoin(path, "."), "': ", message));
  }

  // The value of `key` in `object` (at `parent`), nullptr when absent and optional.
  absl::StatusOr<const Json*> Find(const Json& object, const KeyPath& parent,
                                   const std::string& key, bool required) const {
    const auto it = object.find(key);
    if (it != object.end()) return &*it;
    if (!required) return nullptr;
    const std::string in = parent.empty() ? std::string("the top-level object")
                                          : absl::StrCat("'", absl::StrJoin(parent, "."), "'");
    return absl::InvalidArgumentError(
        absl::StrCat(Where(parent), ": missing key '", key, "' in ", in));
  }

  absl::Status TypeError(const KeyPath& path, absl::string_view expected, const Json& value) const {
    constexpr size_t kMaxShown = 60;  // a whole object would drown the message
    std::string shown = value.dump();
    if (shown.size() > kMaxShown) shown = shown.substr(0, kMaxShown) + "...";
    return Error(path,
                 absl::StrCat("expected ", expected, ", found ", value.type_name(), " ", shown));
  }

  absl::StatusOr<double> Number(const Json& object, const KeyPath& parent,
                                const std::string& key) const {
    A3D_ASSIGN_OR_RETURN(const Json* value, Find(object, parent, key, true));
    if (!value->is_number()) return TypeError(Child(parent, key), "a number", *value);
    return value->get<double>();
  }

  absl::StatusOr<int> Integer(const Json& object, const KeyPath& parent,
                              const std::string& key) const {
    A3D_ASSIGN_OR_RETURN(const Json* value, Find(object, parent, key, true));
    // get<int> would wrap silently, so the range is checked on the 64-bit value.
    if (!value->is_number_integer() || value->get<int64_t>() < 0 ||
        value->get<int64_t>() > std::numeric_limits<int>::max()) {
      return TypeError(Child(parent, key), "a non-negative integer", *value);
    }
    return static_cast<int>(value->get<int64_t>());
  }

  absl::StatusOr<std::vector<double>> Numbers(const Json& value, const KeyPath& path,
                                              std::optional<size_t> size) const {
    const std::string expected =
        size ? absl::StrCat("an array of ", *size, " numbers") : "an array of numbers";
    if (!value.is_array() || (size && value.size() != *size)) {
      return TypeError(path, expected, value);
    }
    std::vector<double> numbers;
    for (const Json& element : value) {
      if (!element.is_number()) return TypeError(path, expected, value);
      numbers.push_back(element.get<double>());
    }
    return numbers;
  }

  static KeyPath Child(KeyPath parent, const std::string& key) {
    parent.push_back(key);
    return parent;
  }

 private:
  std::string_view text_;
  std::string source_;
};

absl::Status ParseModel(const JsonFields& fields, const Json& object, const KeyPath& parent,
                        Camera* camera) {
  A3D_ASSIGN_OR_RETURN(const Json* model, fields.Find(object, parent, "model", false));
  if (model != nullptr) {
    const KeyPath path = JsonFields::Child(parent, "model");
    if (!model->is_string()) return fields.TypeError(path, "a string", *model);
    absl::StatusOr<CameraModelType> type = ParseCameraModelName(model->get<std::string>());
    if (!type.ok()) return fields.Error(path, type.status().message());
    camera->model = *type;
  }
  A3D_ASSIGN_OR_RETURN(const Json* distortion, fields.Find(object, parent, "distortion", false));
  if (distortion != nullptr) {
    A3D_ASSIGN_OR_RETURN(
        camera->distortion,
        fields.Numbers(*distortion, JsonFields::Child(parent, "distortion"), std::nullopt));
  }
  return absl::OkStatus();
}

// The intrinsics keys shared by the top level and "hd_camera".
absl::StatusOr<Camera> ParseCameraObject(const JsonFields& fields, const Json& object,
                                         const KeyPath& parent) {
  Camera camera;
  A3D_ASSIGN_OR_RETURN(camera.width, fields.Integer(object, parent, "width"));
  A3D_ASSIGN_OR_RETURN(camera.height, fields.Integer(object, parent, "height"));
  A3D_ASSIGN_OR_RETURN(camera.fx, fields.Number(object, parent, "fx"));
  A3D_ASSIGN_OR_RETURN(camera.fy, fields.Number(object, parent, "fy"));
  A3D_ASSIGN_OR_RETURN(camera.cx, fields.Number(object, parent, "cx"));
  A3D_ASSIGN_OR_RETURN(camera.cy, fields.Number(object, parent, "cy"));
  A3D_RETURN_IF_ERROR(ParseModel(fields, object, parent, &camera));
  const absl::Status valid = camera.Validate();
  if (!valid.ok()) {
    const std::string prefix = parent.empty() ? "" : absl::StrCat("'", parent.back(), "': ");
    return absl::InvalidArgumentError(
        absl::StrCat(fields.Where(parent), ": ", prefix, "invalid intrinsics: ", valid.message()));
  }
  return camera;
}

absl::StatusOr<Rigid3d> ParseRgbFromHd(const JsonFields& fields, const Json& hd,
                                       const KeyPath& hd_path) {
  A3D_ASSIGN_OR_RETURN(const Json* extrinsics, fields.Find(hd, hd_path, "rgb_from_hd", true));
  const KeyPath path = JsonFields::Child(hd_path, "rgb_from_hd");
  if (!extrinsics->is_object()) return fields.TypeError(path, "an object", *extrinsics);
  A3D_ASSIGN_OR_RETURN(const Json* q, fields.Find(*extrinsics, path, "quaternion_xyzw", true));
  A3D_ASSIGN_OR_RETURN(std::vector<double> q_xyzw,
                       fields.Numbers(*q, JsonFields::Child(path, "quaternion_xyzw"), 4));
  A3D_ASSIGN_OR_RETURN(const Json* t, fields.Find(*extrinsics, path, "translation_m", true));
  A3D_ASSIGN_OR_RETURN(std::vector<double> t_m,
                       fields.Numbers(*t, JsonFields::Child(path, "translation_m"), 3));
  absl::StatusOr<Rigid3d> rgb_from_hd =
      RigidFromTum({t_m[0], t_m[1], t_m[2], q_xyzw[0], q_xyzw[1], q_xyzw[2], q_xyzw[3]});
  if (!rgb_from_hd.ok()) return fields.Error(path, rgb_from_hd.status().message());
  return rgb_from_hd;
}

absl::StatusOr<HdCameraConfig> ParseHdCamera(const JsonFields& fields, const Json& hd) {
  const KeyPath path = {"hd_camera"};
  if (!hd.is_object()) return fields.TypeError(path, "an object", hd);
  HdCameraConfig config;
  A3D_ASSIGN_OR_RETURN(config.camera, ParseCameraObject(fields, hd, path));
  A3D_ASSIGN_OR_RETURN(config.rgb_from_hd, ParseRgbFromHd(fields, hd, path));
  A3D_ASSIGN_OR_RETURN(const Json* list, fields.Find(hd, path, "image_list", false));
  if (list != nullptr) {
    const KeyPath list_path = JsonFields::Child(path, "image_list");
    if (!list->is_string() || list->get<std::string>().empty() ||
        fs::path(list->get<std::string>()).is_absolute()) {
      return fields.TypeError(list_path, "a relative file name", *list);
    }
    config.image_list = list->get<std::string>();
  }
  return config;
}

absl::StatusOr<ScanCameraConfig> ParseConfig(const JsonFields& fields, const Json& root) {
  if (!root.is_object()) return fields.TypeError({}, "an object", root);
  ScanCameraConfig config;
  A3D_ASSIGN_OR_RETURN(config.camera, ParseCameraObject(fields, root, {}));
  A3D_ASSIGN_OR_RETURN(const Json* scale, fields.Find(root, {}, "depth_scale", false));
  if (scale != nullptr) {
    if (!scale->is_number() || !(scale->get<double>() > 0) ||
        !std::isfinite(scale->get<double>())) {
      return fields.TypeError({"depth_scale"}, "a positive number (units per metre)", *scale);
    }
    config.depth_scale = scale->get<double>();
  }
  A3D_ASSIGN_OR_RETURN(const Json* hd, fields.Find(root, {}, "hd_camera", false));
  if (hd != nullptr) {
    A3D_ASSIGN_OR_RETURN(config.hd, ParseHdCamera(fields, *hd));
  }
  return config;
}

// nlohmann's message without its "[json.exception.parse_error.101] parse error at line 3,
// column 5: " prefix, since we print the position ourselves.
std::string ParseErrorReason(const std::string& what) {
  const size_t column = what.find(", column ");
  const size_t colon = column == std::string::npos ? column : what.find(": ", column);
  return colon == std::string::npos ? what : what.substr(colon + 2);
}

}  // namespace

Camera KinectDefaultCamera() { return Camera::Pinhole(640, 480, 525.0, 525.0, 319.5, 239.5); }

Camera IclNuimDefaultCamera() { return Camera::Pinhole(640, 480, 481.2, -480.0, 319.5, 239.5); }

absl::StatusOr<ScanCameraConfig> ParseCameraJson(std::string_view content,
                                                 std::string_view source_name) {
  const JsonFields fields(content, source_name);
  // The nlohmann boundary: everything it throws becomes a Status here.
  try {
    const Json root = Json::parse(content);
    return ParseConfig(fields, root);
  } catch (const Json::parse_error& e) {
    const size_t offset = e.byte > 0 ? e.byte - 1 : 0;
    return absl::InvalidArgumentError(
        absl::StrCat(ToAbsl(source_name), ":", LineOfOffset(content, offset),
                     ": not valid JSON: ", ParseErrorReason(e.what())));
  } catch (const Json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(source_name), ": ", e.what()));
  }
}

nlohmann::ordered_json CameraToJson(const Camera& camera) {
  nlohmann::ordered_json json;
  json["width"] = camera.width;
  json["height"] = camera.height;
  json["fx"] = camera.fx;
  json["fy"] = camera.fy;
  json["cx"] = camera.cx;
  json["cy"] = camera.cy;
  json["model"] = std::string(CameraModelName(camera.model));
  json["distortion"] = camera.distortion;
  return json;
}

absl::StatusOr<ScanCameraConfig> ReadCameraJson(const fs::path& path) {
  A3D_ASSIGN_OR_RETURN(const std::string content, ReadFileToString(path));
  return ParseCameraJson(content, path.string());
}

std::string FormatCameraJson(const ScanCameraConfig& config) {
  nlohmann::ordered_json json = CameraToJson(config.camera);
  if (config.depth_scale) json["depth_scale"] = *config.depth_scale;
  if (config.hd) {
    nlohmann::ordered_json hd = CameraToJson(config.hd->camera);
    const std::array<double, 7> t_q = RigidToTum(config.hd->rgb_from_hd);
    hd["rgb_from_hd"]["quaternion_xyzw"] = {t_q[3], t_q[4], t_q[5], t_q[6]};
    hd["rgb_from_hd"]["translation_m"] = {t_q[0], t_q[1], t_q[2]};
    hd["image_list"] = config.hd->image_list;
    json["hd_camera"] = hd;
  }
  return json.dump(2) + "\n";
}

absl::Status LoadScanCamera(const fs::path& dir, const IntrinsicsDefaults& defaults,
                            RgbdScan* scan) {
  const fs::path path = dir / kCameraJsonName;
  if (!fs::exists(path)) {
    scan->camera = defaults.camera;
    scan->depth_scale = defaults.depth_scale;
    scan->intrinsics_source = defaults.name;
    scan->intrinsics_defaulted = true;
    return absl::OkStatus();
  }
  A3D_ASSIGN_OR_RETURN(ScanCameraConfig config, ReadCameraJson(path));
  scan->camera = config.camera;
  scan->depth_scale = config.depth_scale.value_or(defaults.depth_scale);
  scan->intrinsics_source = std::string(kCameraJsonName);
  scan->intrinsics_defaulted = false;
  if (config.hd) {
    HdColourStream hd{config.hd->camera, config.hd->rgb_from_hd, config.hd->image_list, {}};
    absl::StatusOr<std::vector<TimedFile>> images = ReadTumFileList(dir / hd.image_list);
    if (!images.ok()) return Annotate(images.status(), "hd_camera.image_list of camera.json");
    hd.images = *std::move(images);
    scan->hd = std::move(hd);
  }
  return absl::OkStatus();
}

}  // namespace a3d
