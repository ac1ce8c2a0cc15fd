// `a3d roi-definitions upload|list|delete`, `a3d rois list|replace|delete|manual-upload|manual-delete` and
// `a3d roi-polygons upload|show|delete` (RoiService, docs/rois.md).
#include <fmt/format.h>

#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "absl/strings/str_join.h"
#include "client/cli_args.h"
#include "client/cli_text.h"
#include "client/command_helpers.h"
#include "client/server_commands.h"

namespace a3d::client {

namespace fs = std::filesystem;

namespace {

using Stub = pb::RoiService::Stub;

constexpr char kDefinitionsFile[] = "roi_definitions.json";

absl::StatusOr<std::string> ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(fmt::format("{}: cannot open", path.string()));
  std::ostringstream bytes;
  bytes << in.rdbuf();
  if (in.bad()) return absl::DataLossError(fmt::format("{}: read error", path.string()));
  return bytes.str();
}

// The image paths FILE.json names, checked just enough to say which file is missing here
// (the server validates the whole set).
absl::StatusOr<std::set<std::string>> ImagesOf(const std::string& text, const fs::path& json_file) {
  const nlohmann::json file = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (file.is_discarded() || !file.is_object() || !file.contains("rois") || !file["rois"].is_array()) {
    return absl::InvalidArgumentError(fmt::format("{}: want {{\"rois\": [...]}} (docs/rois.md)", json_file.string()));
  }
  std::set<std::string> images;
  for (const nlohmann::json& roi : file["rois"]) {
    if (!roi.is_object() || !roi.contains("parts") || !roi["parts"].is_array()) continue;
    for (const nlohmann::json& part : roi["parts"]) {
      if (part.is_object() && part.contains("image") && part["image"].is_string()) images.insert(part["image"].get<std::string>());
    }
  }
  return images;
}

// "x y z" in metres, or "-".
std::string Centroid(const google::protobuf::RepeatedField<double>& centroid) {
  if (centroid.size() != 3) return "-";
  return fmt::format("{:.3f} {:.3f} {:.3f}", centroid[0], centroid[1], centroid[2]);
}

std::string SourceName(pb::RoiSource source) {
  switch (source) {
    case pb::ROI_SOURCE_AUTO: return "auto";
    case pb::ROI_SOURCE_MANUAL: return "manual";
    default: return "-";
  }
}

void PrintDefinitions(const CommandContext& ctx, const pb::RoiDefinitions& definitions) {
  if (ctx.json) {
    PrintJson(ctx, definitions);
    return;
  }
  const int64_t study_id = definitions.study_id().value();
  if (definitions.rois().empty()) {
    ctx.Out() << fmt::format("no ROI definitions in study {} (upload them: a3d roi-definitions upload --study {} FILE.json)\n",
                             study_id, study_id);
    return;
  }
  Table table({{"ID", Table::Align::kRight}, {"NAME"}, {"PARTS", Table::Align::kRight}, {"IMAGES"}});
  for (const pb::Roi& roi : definitions.rois()) {
    std::vector<std::string> images;
    for (const pb::RoiPart& part : roi.parts()) {
      images.push_back(fmt::format("{}: {} ({}x{})", part.part(), part.image(), part.width(), part.height()));
    }
    table.AddRow({std::to_string(roi.id().value()), roi.name(), std::to_string(roi.parts_size()), absl::StrJoin(images, ", ")});
  }
  ctx.Out() << table.Render();
}

void PrintModelRois(const CommandContext& ctx, const pb::ModelRois& rois) {
  if (ctx.json) {
    PrintJson(ctx, rois);
    return;
  }
  const int64_t model_id = rois.model_id().value();
  if (rois.has_manual_rois3d()) {
    std::vector<std::string> ids;
    for (const pb::RoiId& id : rois.manual_roi_ids()) ids.push_back(std::to_string(id.value()));
    ctx.Out() << fmt::format("manual 3D ROIs: {} (applied by project-rois)\n", absl::StrJoin(ids, ", "));
  }
  if (rois.rois().empty()) {
    ctx.Out() << fmt::format("no ROIs on model {} (run project-rois on its scan, or upload them: a3d rois replace --model {} "
                             "--faces roi_faces.csv --rois rois.json)\n",
                             model_id, model_id);
    return;
  }
  ctx.Out() << fmt::format("model {} (scan {}): {} ROIs, source {}{}{}\n", model_id, rois.scan_id().value(), rois.rois_size(),
                           SourceName(rois.source()),
                           rois.job_id().value() > 0 ? fmt::format(" (job {})", rois.job_id().value()) : "",
                           rois.files().count("mesh_rois") ? ", labelled mesh" : ", no labelled mesh");
  Table table({{"ID", Table::Align::kRight}, {"NAME"}, {"FACES", Table::Align::kRight}, {"AREA M2", Table::Align::kRight},
               {"CENTROID M"}, {"COMPONENTS", Table::Align::kRight}});
  for (const pb::ModelRoi& roi : rois.rois()) {
    table.AddRow({std::to_string(roi.id().value()), roi.name().empty() ? "-" : roi.name(), std::to_string(roi.faces()),
                  fmt::format("{:.4f}", roi.area_m2()), Centroid(roi.centroid_m()), std::to_string(roi.components_size())});
  }
  ctx.Out() << table.Render();
}

void PrintPolygons(const CommandContext& ctx, const pb::ScanRoiPolygons& polygons) {
  if (ctx.json) {
    PrintJson(ctx, polygons);
    return;
  }
  std::vector<std::string> rois;
  for (const pb::RoiId& id : polygons.roi_ids()) rois.push_back(std::to_string(id.value()));
  FieldList fields;
  fields.Add("scan", std::to_string(polygons.scan_id().value()));
  fields.Add("polygons", std::to_string(polygons.polygons()));
  fields.Add("frames", std::to_string(polygons.frames()));
  fields.Add("ROIs", rois.empty() ? "-" : absl::StrJoin(rois, ", "));
  fields.Add("csv", polygons.csv().sha256());
  fields.Add("updated", FormatUnixNs(polygons.updated_unix_ns()));
  ctx.Out() << fields.Render();
}

absl::StatusOr<pb::BlobRef> Upload(const CommandContext& ctx, int64_t study_id, const fs::path& file,
                                   const std::string& media_type) {
  return rpc::UploadFile(ctx.server->blobs(), study_id, file, media_type, ctx.server->Transfer({}));
}

// The study a model or scan belongs to, for its uploads.
absl::StatusOr<int64_t> StudyOfModel(const CommandContext& ctx, int64_t model_id) {
  pb::ListModelRoisRequest request;
  *request.mutable_model_id() = MakeId<pb::ModelId>(model_id);
  A3D_ASSIGN_OR_RETURN(const pb::ModelRois rois, Unary(ctx, ctx.server->rois(), &Stub::ListModelRois, request));
  return rois.study_id().value();
}

}  // namespace

absl::Status RoiDefinitionsUpload(const CommandContext& ctx, int64_t study_id, const fs::path& json_file) {
  A3D_RETURN_IF_ERROR(GetStudy(ctx, study_id).status());
  A3D_ASSIGN_OR_RETURN(const std::string text, ReadFile(json_file));
  A3D_ASSIGN_OR_RETURN(const std::set<std::string> images, ImagesOf(text, json_file));
  const fs::path folder = json_file.parent_path();
  std::map<std::string, pb::BlobRef> entries;  // sorted paths, as a FileTree wants
  for (const std::string& image : images) {
    const fs::path path = folder / image;
    std::error_code error;
    if (!fs::is_regular_file(path, error)) {
      return absl::NotFoundError(fmt::format("{}: image '{}' ({}) does not exist", json_file.string(), image, path.string()));
    }
    A3D_ASSIGN_OR_RETURN(entries[image], Upload(ctx, study_id, path, rpc::MediaTypeForPath(path)));
  }
  A3D_ASSIGN_OR_RETURN(entries[kDefinitionsFile], rpc::UploadBytes(ctx.server->blobs(), study_id, text, "application/json",
                                                                   ctx.server->Transfer({})));
  pb::FileTree tree;
  for (const auto& [path, blob] : entries) {
    pb::TreeEntry* entry = tree.add_entries();
    entry->set_path(path);
    *entry->mutable_blob() = blob;
  }
  pb::SetRoiDefinitionsRequest request;
  *request.mutable_study_id() = MakeId<pb::StudyId>(study_id);
  A3D_ASSIGN_OR_RETURN(*request.mutable_folder(), rpc::UploadBytes(ctx.server->blobs(), study_id, rpc::TreeToJson(tree),
                                                                   rpc::kTreeMediaType, ctx.server->Transfer({})));
  A3D_ASSIGN_OR_RETURN(const pb::RoiDefinitions definitions, Unary(ctx, ctx.server->rois(), &Stub::SetRoiDefinitions, request));
  if (!ctx.json) {
    ctx.Out() << fmt::format("stored {} ROI definitions ({} images) in study {}\n", definitions.rois_size(), images.size(),
                             study_id);
  }
  PrintDefinitions(ctx, definitions);
  return absl::OkStatus();
}

absl::Status RoiDefinitionsList(const CommandContext& ctx, int64_t study_id) {
  pb::GetRoiDefinitionsRequest request;
  *request.mutable_study_id() = MakeId<pb::StudyId>(study_id);
  A3D_ASSIGN_OR_RETURN(const pb::RoiDefinitions definitions, Unary(ctx, ctx.server->rois(), &Stub::GetRoiDefinitions, request));
  PrintDefinitions(ctx, definitions);
  return absl::OkStatus();
}

absl::Status RoiDefinitionsDelete(const CommandContext& ctx, int64_t study_id, int64_t roi_id) {
  pb::RoiDefinitions left;
  if (roi_id > 0) {
    pb::DeleteRoiRequest request;
    *request.mutable_study_id() = MakeId<pb::StudyId>(study_id);
    *request.mutable_roi_id() = MakeId<pb::RoiId>(roi_id);
    A3D_ASSIGN_OR_RETURN(left, Unary(ctx, ctx.server->rois(), &Stub::DeleteRoi, request));
  } else {
    pb::DeleteRoiDefinitionsRequest request;
    *request.mutable_study_id() = MakeId<pb::StudyId>(study_id);
    A3D_ASSIGN_OR_RETURN(left, Unary(ctx, ctx.server->rois(), &Stub::DeleteRoiDefinitions, request));
  }
  if (ctx.json) {
    PrintJson(ctx, left);
  } else {
    ctx.Out() << (roi_id > 0 ? fmt::format("deleted ROI definition {} of study {}; {} left\n", roi_id, study_id, left.rois_size())
                             : fmt::format("deleted every ROI definition of study {}\n", study_id));
  }
  return absl::OkStatus();
}

absl::Status ModelRoisList(const CommandContext& ctx, int64_t model_id) {
  pb::ListModelRoisRequest request;
  *request.mutable_model_id() = MakeId<pb::ModelId>(model_id);
  A3D_ASSIGN_OR_RETURN(const pb::ModelRois rois, Unary(ctx, ctx.server->rois(), &Stub::ListModelRois, request));
  PrintModelRois(ctx, rois);
  return absl::OkStatus();
}

absl::Status ModelRoisReplace(const CommandContext& ctx, const ModelRoisReplaceArgs& args) {
  A3D_ASSIGN_OR_RETURN(const int64_t study_id, StudyOfModel(ctx, args.model_id));
  pb::ReplaceModelRoisRequest request;
  *request.mutable_model_id() = MakeId<pb::ModelId>(args.model_id);
  A3D_ASSIGN_OR_RETURN(*request.mutable_roi_faces(), Upload(ctx, study_id, args.roi_faces, "text/csv"));
  A3D_ASSIGN_OR_RETURN(*request.mutable_rois(), Upload(ctx, study_id, args.rois, "application/json"));
  if (!args.mesh_rois.empty()) {
    A3D_ASSIGN_OR_RETURN(*request.mutable_mesh_rois(), Upload(ctx, study_id, args.mesh_rois, rpc::MediaTypeForPath(args.mesh_rois)));
  }
  A3D_ASSIGN_OR_RETURN(const pb::ModelRois rois, Unary(ctx, ctx.server->rois(), &Stub::ReplaceModelRois, request));
  PrintModelRois(ctx, rois);
  return absl::OkStatus();
}

absl::Status ModelRoisDelete(const CommandContext& ctx, int64_t model_id, int64_t roi_id) {
  pb::ModelRois left;
  if (roi_id > 0) {
    pb::DeleteModelRoiRequest request;
    *request.mutable_model_id() = MakeId<pb::ModelId>(model_id);
    *request.mutable_roi_id() = MakeId<pb::RoiId>(roi_id);
    A3D_ASSIGN_OR_RETURN(left, Unary(ctx, ctx.server->rois(), &Stub::DeleteModelRoi, request));
  } else {
    pb::DeleteModelRoisRequest request;
    *request.mutable_model_id() = MakeId<pb::ModelId>(model_id);
    A3D_ASSIGN_OR_RETURN(left, Unary(ctx, ctx.server->rois(), &Stub::DeleteModelRois, request));
  }
  if (ctx.json) {
    PrintJson(ctx, left);
  } else {
    ctx.Out() << (roi_id > 0 ? fmt::format("deleted ROI {} of model {}; {} left (the labelled mesh is dropped until "
                                           "project-rois runs again)\n", roi_id, model_id, left.rois_size())
                             : fmt::format("deleted every ROI of model {}\n", model_id));
  }
  return absl::OkStatus();
}

absl::Status ModelManualRoisUpload(const CommandContext& ctx, int64_t model_id, const fs::path& rois3d) {
  A3D_ASSIGN_OR_RETURN(const int64_t study_id, StudyOfModel(ctx, model_id));
  pb::SetModelManualRoisRequest request;
  *request.mutable_model_id() = MakeId<pb::ModelId>(model_id);
  A3D_ASSIGN_OR_RETURN(*request.mutable_rois3d(), Upload(ctx, study_id, rois3d, "application/json"));
  A3D_ASSIGN_OR_RETURN(const pb::ModelRois rois, Unary(ctx, ctx.server->rois(), &Stub::SetModelManualRois, request));
  PrintModelRois(ctx, rois);
  return absl::OkStatus();
}

absl::Status ModelManualRoisDelete(const CommandContext& ctx, int64_t model_id) {
  pb::DeleteModelManualRoisRequest request;
  *request.mutable_model_id() = MakeId<pb::ModelId>(model_id);
  A3D_ASSIGN_OR_RETURN(const pb::ModelRois rois, Unary(ctx, ctx.server->rois(), &Stub::DeleteModelManualRois, request));
  if (ctx.json) {
    PrintJson(ctx, rois);
  } else {
    ctx.Out() << fmt::format("deleted the manual 3D ROIs of model {}\n", model_id);
  }
  return absl::OkStatus();
}

absl::Status RoiPolygonsUpload(const CommandContext& ctx, int64_t scan_id, const fs::path& csv) {
  pb::GetScanRequest get;
  *get.mutable_id() = MakeId<pb::ScanId>(scan_id);
  A3D_ASSIGN_OR_RETURN(const pb::Scan scan, Unary(ctx, ctx.server->studies(), &pb::StudyService::Stub::GetScan, get));
  pb::SetScanRoiPolygonsRequest request;
  *request.mutable_scan_id() = scan.id();
  A3D_ASSIGN_OR_RETURN(*request.mutable_csv(), Upload(ctx, scan.study_id().value(), csv, "text/csv"));
  A3D_ASSIGN_OR_RETURN(const pb::ScanRoiPolygons polygons, Unary(ctx, ctx.server->rois(), &Stub::SetScanRoiPolygons, request));
  PrintPolygons(ctx, polygons);
  return absl::OkStatus();
}

absl::Status RoiPolygonsShow(const CommandContext& ctx, int64_t scan_id) {
  pb::GetScanRoiPolygonsRequest request;
  *request.mutable_scan_id() = MakeId<pb::ScanId>(scan_id);
  A3D_ASSIGN_OR_RETURN(const pb::ScanRoiPolygons polygons, Unary(ctx, ctx.server->rois(), &Stub::GetScanRoiPolygons, request));
  PrintPolygons(ctx, polygons);
  return absl::OkStatus();
}

absl::Status RoiPolygonsDelete(const CommandContext& ctx, int64_t scan_id) {
  pb::DeleteScanRoiPolygonsRequest request;
  *request.mutable_scan_id() = MakeId<pb::ScanId>(scan_id);
  A3D_ASSIGN_OR_RETURN(const pb::ScanRoiPolygons polygons,
                       Unary(ctx, ctx.server->rois(), &Stub::DeleteScanRoiPolygons, request));
  if (ctx.json) {
    PrintJson(ctx, polygons);
  } else {
    ctx.Out() << fmt::format("deleted the {} manual ROI polygons of scan {}\n", polygons.polygons(), scan_id);
  }
  return absl::OkStatus();
}

}  // namespace a3d::client
