#include "server/api/request_metrics.h"

#include <sstream>

namespace a3d::server {

namespace {

// Label values escape backslash, double quote and newline (the exposition format's rule).
std::string EscapeLabel(std::string_view value) {
  std::string out;
  out.reserve(value.size());
  for (char c : value) {
    if (c == '\\' || c == '"') {
      out.push_back('\\');
      out.push_back(c);
    } else if (c == '\n') {
      out += "\\n";
    } else {
      out.push_back(c);
    }
  }
  return out;
}

void Gauge(std::ostringstream& out, std::string_view name, std::string_view help, int64_t value,
           std::string_view type = "gauge") {
  out << "# HELP " << name << ' ' << help << "\n# TYPE " << name << ' ' << type << '\n'
      << name << ' ' << value << '\n';
}

void Counters(std::ostringstream& out, std::string_view name, std::string_view help,
              std::string_view what_label, std::string_view outcome_label,
              const RequestCounters& counters) {
  out << "# HELP " << name << ' ' << help << "\n# TYPE " << name << " counter\n";
  for (const auto& [key, count] : counters.Snapshot()) {
    out << name << '{' << what_label << "=\"" << EscapeLabel(key.first) << "\","
        << outcome_label << "=\"" << EscapeLabel(key.second) << "\"} " << count << '\n';
  }
}

}  // namespace

void RequestCounters::Add(std::string_view what, std::string_view outcome) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++counts_[{std::string(what), std::string(outcome)}];
}

std::map<std::pair<std::string, std::string>, int64_t> RequestCounters::Snapshot() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return counts_;
}

std::string RenderMetrics(const ServiceMetrics& service, const RequestCounters& http,
                          const RequestCounters& grpc) {
  std::ostringstream out;
  out << "# HELP a3d_jobs Jobs in the queue by state.\n# TYPE a3d_jobs gauge\n";
  for (const auto& [state, count] : service.jobs_by_state) {
    out << "a3d_jobs{state=\"" << EscapeLabel(state) << "\"} " << count << '\n';
  }
  Gauge(out, "a3d_blobs", "Blobs in the store.", service.blobs);
  Gauge(out, "a3d_blob_bytes", "Bytes of all blobs in the store.", service.blob_bytes);
  Gauge(out, "a3d_uploads_open", "Uploads declared and not yet complete.", service.uploads_open);
  Gauge(out, "a3d_uploaded_bytes_total", "Upload bytes accepted since the server started.",
        service.uploaded_bytes_total, "counter");
  Gauge(out, "a3d_capture_sessions_open", "Capture sessions not yet finished.",
        service.capture_sessions_open);
  Counters(out, "a3d_http_requests_total", "HTTP requests by route and status.", "route",
           "status", http);
  Counters(out, "a3d_grpc_requests_total", "gRPC calls by method and status code.", "method",
           "code", grpc);
  return out.str();
}

}  // namespace a3d::server
