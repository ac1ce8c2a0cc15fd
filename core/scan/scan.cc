#include "core/scan/scan.h"

namespace a3d {

std::string_view ScanLayoutName(ScanLayout layout) {
  switch (layout) {
    case ScanLayout::kTum:
      return "tum";
    case ScanLayout::kImageFolders:
      return "image_folders";
  }
  return "unknown";
}

}  // namespace a3d
