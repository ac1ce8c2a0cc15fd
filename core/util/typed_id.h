#pragma once
// Typed integer ids: a StudyId cannot be passed where a RecordingId is expected.

#include <cstdint>
#include <functional>
#include <ostream>

namespace a3d {

template <typename Tag>
class TypedId {
 public:
  constexpr TypedId() = default;
  constexpr explicit TypedId(int64_t value) : value_(value) {}

  constexpr int64_t value() const { return value_; }
  // Id 0 is reserved for "not assigned".
  constexpr bool valid() const { return value_ > 0; }

  friend constexpr auto operator<=>(TypedId, TypedId) = default;
  friend std::ostream& operator<<(std::ostream& os, TypedId id) { return os << id.value_; }

  template <typename H>
  friend H AbslHashValue(H h, TypedId id) {
    return H::combine(std::move(h), id.value_);
  }

 private:
  int64_t value_ = 0;
};

#define A3D_DEFINE_TYPED_ID(Name) \
  struct Name##Tag {};            \
  using Name = ::a3d::TypedId<Name##Tag>

A3D_DEFINE_TYPED_ID(StudyId);
A3D_DEFINE_TYPED_ID(ParticipantId);
A3D_DEFINE_TYPED_ID(ScanId);
A3D_DEFINE_TYPED_ID(RecordingId);
A3D_DEFINE_TYPED_ID(ModelId);
A3D_DEFINE_TYPED_ID(RoiId);
A3D_DEFINE_TYPED_ID(JobId);

}  // namespace a3d

template <typename Tag>
struct std::hash<a3d::TypedId<Tag>> {
  size_t operator()(a3d::TypedId<Tag> id) const { return std::hash<int64_t>()(id.value()); }
};
