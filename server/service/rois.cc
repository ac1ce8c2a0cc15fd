// ROIs (issue 8, docs/rois.md): the ROI definitions of a study and the manual 2D polygons of
// a scan (the 3D ROIs of a model are in model_rois.cc). Definitions are rows per ROI plus the
// folder the jobs get as input "definitions" (roi_definitions.json written from the rows,
// the images next to it), replaced together in one transaction. Images are decoded outside
// the lock.
#include <map>
#include <set>

#include "absl/strings/str_cat.h"
#include "core/scan/scan_summary.h"
#include "core/util/status.h"
#include "proto/rpc/blob_transfer.h"
#include "server/service/roi_files.h"
#include "server/service/service_impl.h"

namespace a3d::server {

namespace {

std::string PartLabel(const pb::Roi& roi, const pb::RoiPart& part) {
  return absl::StrCat(RoiLabel(roi), " part ", part.part(), " (image '", part.image(), "')");
}

}  // namespace

absl::StatusOr<pb::BlobRef> ServiceImpl::StoreBytesLocked(const std::string& bytes, int64_t study_id,
                                                          const std::string& media_type) {
  A3D_ASSIGN_OR_RETURN(std::string sha256, blobs_->PutBytes(bytes));
  return RecordBlob(sha256, static_cast<int64_t>(bytes.size()), media_type, study_id);
}

// ---------------------------------------------------------------------------- definitions

absl::StatusOr<pb::RoiDefinitions> ServiceImpl::LoadRoiDefinitions(int64_t study_id) {
  pb::RoiDefinitions definitions;
  definitions.mutable_study_id()->set_value(study_id);
  A3D_ASSIGN_OR_RETURN(Statement rows,
                       db_->Prepare("SELECT roi_json FROM roi_definitions WHERE study_id = ? ORDER BY roi_id"));
  rows.Bind(1, study_id);
  while (true) {
    A3D_ASSIGN_OR_RETURN(const bool row, rows.Step());
    if (!row) break;
    A3D_RETURN_IF_ERROR(FromJson(rows.ColumnText(0), definitions.add_rois(), "ROI definition"));
  }
  A3D_ASSIGN_OR_RETURN(Statement set, db_->Prepare("SELECT folder_sha256, json_sha256, updated_unix_ns "
                                                   "FROM roi_definition_sets WHERE study_id = ?"));
  set.Bind(1, study_id);
  A3D_ASSIGN_OR_RETURN(const bool found, set.Step());
  if (found) {
    const std::string folder = set.ColumnText(0), json = set.ColumnText(1);
    definitions.set_updated_unix_ns(set.ColumnInt64(2));
    A3D_ASSIGN_OR_RETURN(*definitions.mutable_folder(), LoadBlob(folder));
    A3D_ASSIGN_OR_RETURN(*definitions.mutable_definitions_json(), LoadBlob(json));
  }
  return definitions;
}

absl::StatusOr<pb::RoiDefinitions> ServiceImpl::StoreRoiDefinitions(int64_t study_id, const std::vector<pb::Roi>& rois) {
  A3D_RETURN_IF_ERROR(ValidateRoiSet(rois, absl::StrCat("ROI definitions of study ", study_id)));
  // The folder: roi_definitions.json and each image once at its path.
  std::map<std::string, std::pair<pb::BlobRef, std::string>> images;  // path -> blob, who uses it
  for (const pb::Roi& roi : rois) {
    for (const pb::RoiPart& part : roi.parts()) {
      const auto [it, inserted] = images.emplace(part.image(), std::make_pair(part.blob(), PartLabel(roi, part)));
      if (!inserted && it->second.first.sha256() != part.blob().sha256()) {
        return absl::InvalidArgumentError(absl::StrCat(PartLabel(roi, part), " and ", it->second.second,
                                                       " name the same file with different contents; rename one"));
      }
    }
  }
  A3D_RETURN_IF_ERROR(db_->Transaction([&]() -> absl::Status {
           A3D_ASSIGN_OR_RETURN(Statement clear, db_->Prepare("DELETE FROM roi_definitions WHERE study_id = ?"));
           clear.Bind(1, study_id);
           A3D_RETURN_IF_ERROR(clear.Run());
           A3D_ASSIGN_OR_RETURN(Statement clear_set, db_->Prepare("DELETE FROM roi_definition_sets WHERE study_id = ?"));
           clear_set.Bind(1, study_id);
           A3D_RETURN_IF_ERROR(clear_set.Run());
           if (rois.empty()) return absl::OkStatus();
           for (const pb::Roi& roi : rois) {
             A3D_ASSIGN_OR_RETURN(Statement insert,
                                  db_->Prepare("INSERT INTO roi_definitions (study_id, roi_id, name, roi_json) VALUES (?, ?, ?, ?)"));
             insert.Bind(1, study_id).Bind(2, roi.id().value()).Bind(3, roi.name()).Bind(4, ToJson(roi));
             A3D_RETURN_IF_ERROR(insert.Run());
           }
           A3D_ASSIGN_OR_RETURN(const pb::BlobRef json,
                                StoreBytesLocked(RoiDefinitionsJson(rois), study_id, "application/json"));
           pb::FileTree tree;
           bool json_written = false;
           for (const auto& [path, blob] : images) {  // sorted by path, as a FileTree must be
             if (!json_written && path > kRoiDefinitionsFile) {
               pb::TreeEntry* entry = tree.add_entries();
               entry->set_path(kRoiDefinitionsFile);
               *entry->mutable_blob() = json;
               json_written = true;
             }
             pb::TreeEntry* entry = tree.add_entries();
             entry->set_path(path);
             *entry->mutable_blob() = blob.first;
           }
           if (!json_written) {
             pb::TreeEntry* entry = tree.add_entries();
             entry->set_path(kRoiDefinitionsFile);
             *entry->mutable_blob() = json;
           }
           A3D_ASSIGN_OR_RETURN(const pb::BlobRef folder, StoreBytesLocked(rpc::TreeToJson(tree), study_id, rpc::kTreeMediaType));
           A3D_ASSIGN_OR_RETURN(Statement set,
                                db_->Prepare("INSERT INTO roi_definition_sets (study_id, folder_sha256, json_sha256, "
                                             "updated_unix_ns) VALUES (?, ?, ?, ?)"));
           set.Bind(1, study_id).Bind(2, folder.sha256()).Bind(3, json.sha256()).Bind(4, Now());
           return set.Run();
         }));
  return LoadRoiDefinitions(study_id);
}

absl::Status ServiceImpl::ProbeRoiImages(std::vector<pb::Roi>* rois) {
  std::map<std::string, ImageInfo> decoded;  // by sha256: an image several parts share is read once
  for (pb::Roi& roi : *rois) {
    for (pb::RoiPart& part : *roi.mutable_parts()) {
      auto it = decoded.find(part.blob().sha256());
      if (it == decoded.end()) {
        absl::StatusOr<std::string> bytes = blobs_->ReadAll(part.blob().sha256());
        if (!bytes.ok()) return Annotate(bytes.status(), PartLabel(roi, part));
        absl::StatusOr<ImageInfo> info = ProbeEncodedImage(*bytes, part.image());
        if (!info.ok()) {
          return absl::InvalidArgumentError(absl::StrCat(RoiLabel(roi), " part ", part.part(), ": ", info.status().message(),
                                                         "; want a PNG or JPEG"));
        }
        it = decoded.emplace(part.blob().sha256(), *info).first;
      }
      part.set_width(it->second.width);
      part.set_height(it->second.height);
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<pb::RoiDefinitions> ServiceImpl::SetRoiDefinitions(const Principal& principal,
                                                                  const pb::SetRoiDefinitionsRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteAnalysis, study_id));
  pb::FileTree tree;
  {
    std::lock_guard lock(mu_);
    A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
    if (request.folder().sha256().empty()) {
      return absl::InvalidArgumentError("folder is missing: upload roi_definitions.json and its images as a folder tree");
    }
    A3D_RETURN_IF_ERROR(RequireStoredTree(request.folder(), study_id));
  }
  A3D_ASSIGN_OR_RETURN(const std::string tree_json, blobs_->ReadAll(request.folder().sha256()));
  A3D_ASSIGN_OR_RETURN(tree, rpc::ParseTree(tree_json));
  std::map<std::string, pb::BlobRef> files;
  for (const pb::TreeEntry& entry : tree.entries()) files[entry.path()] = entry.blob();
  const auto json_entry = files.find(kRoiDefinitionsFile);
  if (json_entry == files.end()) {
    return absl::InvalidArgumentError(absl::StrCat("the uploaded folder has no ", kRoiDefinitionsFile, " at its root"));
  }
  A3D_ASSIGN_OR_RETURN(const std::string text, blobs_->ReadAll(json_entry->second.sha256()));
  A3D_ASSIGN_OR_RETURN(std::vector<pb::Roi> rois, ParseRoiDefinitionsJson(text, kRoiDefinitionsFile));
  for (pb::Roi& roi : rois) {
    for (pb::RoiPart& part : *roi.mutable_parts()) {
      const auto file = files.find(part.image());
      if (file == files.end()) {
        return absl::InvalidArgumentError(absl::StrCat(kRoiDefinitionsFile, ": ", RoiLabel(roi), " part ", part.part(),
                                                       ": image '", part.image(), "' is not in the uploaded folder"));
      }
      *part.mutable_blob() = file->second;
    }
  }
  A3D_RETURN_IF_ERROR(ProbeRoiImages(&rois));
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
  return StoreRoiDefinitions(study_id, rois);
}

absl::StatusOr<pb::RoiDefinitions> ServiceImpl::GetRoiDefinitions(const Principal& principal,
                                                                  const pb::GetRoiDefinitionsRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, study_id));
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
  return LoadRoiDefinitions(study_id);
}

absl::StatusOr<pb::Roi> ServiceImpl::GetRoi(const Principal& principal, const pb::GetRoiRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, study_id));
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
  A3D_ASSIGN_OR_RETURN(const pb::RoiDefinitions definitions, LoadRoiDefinitions(study_id));
  for (const pb::Roi& roi : definitions.rois()) {
    if (roi.id().value() == request.roi_id().value()) return roi;
  }
  return absl::NotFoundError(absl::StrCat("study ", study_id, " has no ROI definition with id ", request.roi_id().value()));
}

absl::StatusOr<pb::RoiDefinitions> ServiceImpl::PutRoi(const Principal& principal, const pb::PutRoiRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteAnalysis, study_id));
  std::vector<pb::Roi> roi = {request.roi()};
  for (pb::RoiPart& part : *roi[0].mutable_parts()) {
    part.clear_width();
    part.clear_height();
  }
  A3D_RETURN_IF_ERROR(ValidateRoiSet(roi, "PutRoi"));
  {
    std::lock_guard lock(mu_);
    A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
    for (pb::RoiPart& part : *roi[0].mutable_parts()) {
      absl::StatusOr<pb::BlobRef> blob = RequireStudyBlob(part.blob().sha256(), study_id);
      if (!blob.ok()) return Annotate(blob.status(), PartLabel(roi[0], part));
      *part.mutable_blob() = *blob;
    }
  }
  A3D_RETURN_IF_ERROR(ProbeRoiImages(&roi));
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(const pb::RoiDefinitions current, LoadRoiDefinitions(study_id));
  std::vector<pb::Roi> rois;
  for (const pb::Roi& existing : current.rois()) {
    if (existing.id().value() != roi[0].id().value()) rois.push_back(existing);
  }
  rois.push_back(roi[0]);
  return StoreRoiDefinitions(study_id, rois);
}

absl::StatusOr<pb::RoiDefinitions> ServiceImpl::DeleteRoi(const Principal& principal, const pb::DeleteRoiRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteAnalysis, study_id));
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
  A3D_ASSIGN_OR_RETURN(const pb::RoiDefinitions current, LoadRoiDefinitions(study_id));
  std::vector<pb::Roi> rois;
  for (const pb::Roi& roi : current.rois()) {
    if (roi.id().value() != request.roi_id().value()) rois.push_back(roi);
  }
  if (rois.size() == static_cast<size_t>(current.rois_size())) {
    return absl::NotFoundError(absl::StrCat("study ", study_id, " has no ROI definition with id ", request.roi_id().value()));
  }
  return StoreRoiDefinitions(study_id, rois);
}

absl::StatusOr<pb::RoiDefinitions> ServiceImpl::DeleteRoiDefinitions(const Principal& principal,
                                                                     const pb::DeleteRoiDefinitionsRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteAnalysis, study_id));
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
  return StoreRoiDefinitions(study_id, {});
}

// ---------------------------------------------------------------------------- manual polygons of a scan

absl::StatusOr<std::optional<pb::ScanRoiPolygons>> ServiceImpl::LoadScanRoiPolygons(int64_t scan_id) {
  A3D_ASSIGN_OR_RETURN(Statement query, db_->Prepare("SELECT polygons_json FROM scan_roi_polygons WHERE scan_id = ?"));
  query.Bind(1, scan_id);
  A3D_ASSIGN_OR_RETURN(const bool found, query.Step());
  if (!found) return std::optional<pb::ScanRoiPolygons>();
  pb::ScanRoiPolygons polygons;
  A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(0), &polygons, "scan ROI polygons"));
  return std::optional<pb::ScanRoiPolygons>(std::move(polygons));
}

absl::StatusOr<pb::ScanRoiPolygons> ServiceImpl::SetScanRoiPolygons(const Principal& principal,
                                                                    const pb::SetScanRoiPolygonsRequest& request) {
  pb::Scan scan;
  pb::BlobRef csv;
  std::set<int64_t> defined;
  {
    std::lock_guard lock(mu_);
    A3D_ASSIGN_OR_RETURN(scan, LoadScan(request.scan_id().value()));
    A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteAnalysis, scan.study_id().value()));
    if (request.csv().sha256().empty()) return absl::InvalidArgumentError("csv is missing: upload the polygons CSV first");
    A3D_ASSIGN_OR_RETURN(csv, RequireStudyBlob(request.csv().sha256(), scan.study_id().value()));
    A3D_ASSIGN_OR_RETURN(const pb::RoiDefinitions definitions, LoadRoiDefinitions(scan.study_id().value()));
    for (const pb::Roi& roi : definitions.rois()) defined.insert(roi.id().value());
  }
  A3D_ASSIGN_OR_RETURN(const std::string text, blobs_->ReadAll(csv.sha256()));
  A3D_ASSIGN_OR_RETURN(pb::ScanRoiPolygons polygons, ParseRoiPolygonsCsv(text, "polygons CSV"));
  for (const pb::RoiId& roi : polygons.roi_ids()) {
    if (!defined.empty() && !defined.count(roi.value())) {
      return absl::InvalidArgumentError(absl::StrCat("polygons CSV: roi_id ", roi.value(),
                                                     " is not among the ROI definitions of study ", scan.study_id().value()));
    }
  }
  *polygons.mutable_scan_id() = scan.id();
  *polygons.mutable_study_id() = scan.study_id();
  *polygons.mutable_csv() = csv;
  std::lock_guard lock(mu_);
  polygons.set_updated_unix_ns(Now());
  A3D_ASSIGN_OR_RETURN(Statement upsert,
                       db_->Prepare("INSERT OR REPLACE INTO scan_roi_polygons (scan_id, study_id, csv_sha256, polygons_json, "
                                    "updated_unix_ns) VALUES (?, ?, ?, ?, ?)"));
  upsert.Bind(1, scan.id().value()).Bind(2, scan.study_id().value()).Bind(3, csv.sha256()).Bind(4, ToJson(polygons))
      .Bind(5, polygons.updated_unix_ns());
  A3D_RETURN_IF_ERROR(upsert.Run());
  return polygons;
}

absl::StatusOr<pb::ScanRoiPolygons> ServiceImpl::GetScanRoiPolygons(const Principal& principal,
                                                                    const pb::GetScanRoiPolygonsRequest& request) {
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(const pb::Scan scan, LoadScan(request.scan_id().value()));
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, scan.study_id().value()));
  A3D_ASSIGN_OR_RETURN(const std::optional<pb::ScanRoiPolygons> polygons, LoadScanRoiPolygons(scan.id().value()));
  if (!polygons) {
    return absl::NotFoundError(absl::StrCat("scan ", scan.id().value(), " has no manual ROI polygons (upload them with "
                                            "`a3d roi-polygons upload --scan ", scan.id().value(), " FILE.csv`)"));
  }
  return *polygons;
}

absl::StatusOr<pb::ScanRoiPolygons> ServiceImpl::DeleteScanRoiPolygons(const Principal& principal,
                                                                       const pb::DeleteScanRoiPolygonsRequest& request) {
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(const pb::Scan scan, LoadScan(request.scan_id().value()));
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteAnalysis, scan.study_id().value()));
  A3D_ASSIGN_OR_RETURN(const std::optional<pb::ScanRoiPolygons> polygons, LoadScanRoiPolygons(scan.id().value()));
  if (!polygons) return absl::NotFoundError(absl::StrCat("scan ", scan.id().value(), " has no manual ROI polygons"));
  A3D_ASSIGN_OR_RETURN(Statement remove, db_->Prepare("DELETE FROM scan_roi_polygons WHERE scan_id = ?"));
  remove.Bind(1, scan.id().value());
  A3D_RETURN_IF_ERROR(remove.Run());
  return *polygons;
}

}  // namespace a3d::server
